/* Verlet for the host platforms (Reference, CPU), in one tight loop, in either form:
 *
 * leapfrog     v(t + dt/2) = v(t - dt/2) + dt f(t)/m,     x(t + dt) = x(t) + dt v(t + dt/2),
 *              the scheme and velocity convention of openmm.VerletIntegrator (a State's
 *              velocities lag its positions by dt/2);
 * synchronous  v += dt/2 f/m,  x += dt v,  f = f(x),  v += dt/2 f/m  (velocity Verlet: the
 *              same positions, velocities at the positions' instant, so a State needs no
 *              forces to be read; the forces of the step's end are kept for the next step,
 *              and evaluated again at the start of a step() call unless the force says the
 *              context still holds them, see ForceMemo),
 *
 * without the per-particle overhead of OpenMM's reference implementation (which supports
 * constraints; this one refuses them).  It works
 * directly on the ReferencePlatform's arrays, which both the Reference and the CPU
 * platform keep, and refuses any other platform.  Python creates it through its XML
 * serialization proxy (type "GranularVerletIntegrator").
 *
 * Between steps, readReport() gives the reporters what they read of a State, without one:
 * planar positions, synchronous velocities, the kinetic sums and the positions' bounds
 * from the platform's arrays, and (on request) the contact sums of one force evaluation (ContactSums), which
 * the next step reuses (ForceMemo); readCurrents() the Fourier current densities straight
 * from those arrays.  sampleCurrents() takes those currents inside step() instead, where
 * the forces and arrays of the instant are at hand, for takeCurrents() to hand over in
 * blocks.  Python calls them through granularReadReport, granularReadCurrents,
 * granularSampleCurrents and granularTakeCurrents (ctypes).
 */
#ifndef GRANULAR_VERLET_INTEGRATOR_H_
#define GRANULAR_VERLET_INTEGRATOR_H_

#include "HertzForce.h"
#include "openmm/Integrator.h"
#include <string>
#include <vector>

namespace GranularPlugin {

/** The numbers readReport() writes to out. */
const int REPORT_VALUES = 23;

class GranularVerletIntegrator : public OpenMM::Integrator {
public:
    explicit GranularVerletIntegrator(double stepSize, bool synchronous = false);
    void step(int steps) override;
    bool isSynchronous() const { return synchronous; }
    double getVelocityTimeOffset() const override { return synchronous ? 0.0 : 0.5 * getStepSize(); }
    /** Whether readReport() can run: bound to a Reference context whose only force is a
     *  HertzForce on the host.  Otherwise why, in words. */
    std::string reportUnavailable() const;
    /** Fill, for the current instant (reduced units), positions and velocities (n x 2, x y
     *  per grain; v synchronous), forces (n x 2, or NaN where the context holds none at these
     *  positions and none is evaluated) and, with sums, the energy per grain (n) and out[7..12]
     *  below.  out (REPORT_VALUES): time, step, box x, box y, kinetic, potential (NaN where
     *  no forces are at hand), max |z| and |v_z|, contacts, largest overlap, contact stress
     *  xx, xy, yx, yy (the sum of r_a f_b), kinetic sum of m v_a v_b xx, xy, yx, yy, momentum
     *  x, y, smallest x, y, largest x, y of the positions (NaN left out). */
    void readReport(bool sums, double* positions, double* velocities, double* forces,
                    double* energy, double* out);
    /** The current densities j_a(k_n) = N^(-1/2) sum_i v_ia e^(i k_n x_i), k_n = n k1 for
     *  n = 1 .. nk, with synchronous v (reduced units), without copying the arrays out:
     *  out[4 (n - 1) + c] for c = Re j_x, Im j_x, Re j_y, Im j_y, then time and step. */
    void readCurrents(double k1, int nk, double* out);
    /** From now on, take the currents of readCurrents (k1, nk) inside step() at every step
     *  that is a multiple of interval (after the current one), where the forces of that
     *  instant are at hand, and keep up to capacity rows of them for takeCurrents().  One
     *  sampler an integrator: throws if one is active. */
    void sampleCurrents(double k1, int nk, int interval, int capacity);
    /** Hand over the rows taken so far (readCurrents' layout, oldest first) and, with
     *  current, the current instant's if its step is a multiple of the interval and it has
     *  no row yet (read as readCurrents does); at most capacity rows; returns how many.
     *  Throws if the sampler had to leave rows out (capacity reached), or none is active. */
    int takeCurrents(bool current, double* out, int capacity);
protected:
    void initialize(OpenMM::ContextImpl& context) override;
    void cleanup() override;
    std::vector<std::string> getKernelNames() override { return {}; }
    double computeKineticEnergy() override;
    bool kineticEnergyRequiresForce() const override { return !synchronous; }
private:
    std::vector<double> inverseMass, mass;
    std::vector<double> cosines, sines, vx, vy;  // readCurrents' per-grain buffers
    void* data = nullptr;  // the context's ReferencePlatform::PlatformData
    ForceMemo* memo = nullptr;  // the HertzForce whose State forces a step may reuse
    ContactSummer* summer = nullptr;  // the System's only force, when it is a HertzForce on the host
    bool synchronous;
    struct Sampler {  // the currents taken inside step() (sampleCurrents)
        bool active = false, overflow = false;
        double k1 = 0;
        int nk = 0, interval = 1, capacity = 0;
        long long through = 0;       // the last step with a row (taken or handed over)
        std::vector<double> rows;    // rows not handed over yet, 4 nk + 2 doubles each
    } sampler;
    bool sampleDue() const;  // a sampled step without a row yet
    void sampleIfDue();
    void currentsRow(double k1, int nk, double* out);
    void updateForces(bool reuse, int groups);
    bool forcesAtPositions(bool evaluate);
};

} // namespace GranularPlugin

#endif
