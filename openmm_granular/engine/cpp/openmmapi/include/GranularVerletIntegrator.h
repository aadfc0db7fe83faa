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
 * With a damped HertzForce (HertzForce::setDamping; velocity Verlet only) the step adds the
 * damping forces f_d, which need velocities, by a predictor: with f(t) and f_d(t) known,
 *
 *     v' = v + dt/2 (f + f_d)/m,  x += dt v',  v* = v' + dt/2 (f + f_d)/m,
 *     f = f(x),  f_d = f_d(x, v*),  v = v' + dt/2 (f + f_d)/m,
 *
 * v* = v(t) + dt (f + f_d)(t)/m predicts v(t + dt) to O(dt^2), so the scheme stays second
 * order; the force computes f_d in the same pass over its contact list as f (ContactDamper).  The energy
 * dissipated, W = integral of P dt with P = sum over pairs of F_d (-dr/dt) >= 0, is summed
 * by the trapezoidal rule from the P of each f_d, so that kinetic + potential + W is
 * conserved to O(dt^2) (getDissipatedEnergy).  f_d(t) and W are kept between step() calls
 * (a Context's checkpoint keeps them too) with the positions and velocities they belong
 * to: where those were set since, f_d is evaluated again from v(t).  A State's forces are
 * the elastic ones.
 *
 * Where the HertzForce is the System's only force on Reference (ForceMemo), a step's force
 * evaluation goes straight into the context's force array (ForceMemo::evaluateInto: the
 * context's serial zeroing of that array and its sum of the force's own array into it
 * skipped), and within one step() call velocity Verlet's closing kick of a step and the
 * next step's opening kick and drift run in one loop, unless a sampler reads the instant
 * between them: the same operations on each grain in the same order, so the same bits as
 * one step() call a step.
 *
 * It runs without the per-particle overhead of OpenMM's reference implementation (which supports
 * constraints; this one refuses them).  It works
 * directly on the ReferencePlatform's arrays, which both the Reference and the CPU
 * platform keep, and refuses any other platform.  Python creates it through the SWIG
 * wrapper (python/); its XML serialization proxy (type
 * "GranularVerletIntegrator") keeps it in OpenMM's XmlSerializer; it is in serialization/.
 *
 * Between steps, readReport() gives the reporters what they read of a State, without one
 * (for a 2D HertzForce only: reportUnavailable): planar positions, synchronous velocities,
 * the kinetic sums and the positions' bounds from the platform's arrays (ReportRows.h), and (on request) the contact sums of one force
 * evaluation (ContactSums), which the next step reuses (ForceMemo); readCurrents() the
 * Fourier current densities straight from those arrays.  The samplers take such rows inside
 * step() instead, where the forces of the instant are at hand: sampleCurrents() the
 * currents, sampleReports() the values of readReport and a velocity profile's bins (one
 * contact pass a step for all of them); take() hands a sampler's rows over in blocks.
 * Python calls them through the plugin's SWIG wrapper (python/granularplugin.i), which
 * takes numpy arrays and checks their sizes (getNumParticles, getSampleWidth).
 */
#ifndef GRANULAR_VERLET_INTEGRATOR_H_
#define GRANULAR_VERLET_INTEGRATOR_H_

#include "ReportRows.h"
#include "internal/ContactSums.h"
#include "openmm/Integrator.h"
#include <string>
#include <vector>

namespace GranularPlugin {

class StepThreads;  // internal/Workers.h

/** The numbers readReport() writes to out. */
const int REPORT_VALUES = 25;

class GranularVerletIntegrator : public OpenMM::Integrator {
public:
    explicit GranularVerletIntegrator(double stepSize, bool synchronous = false);
    void step(int steps) override;
    bool isSynchronous() const { return synchronous; }
    double getVelocityTimeOffset() const override { return synchronous ? 0.0 : 0.5 * getStepSize(); }
    /** Whether readReport() can run: bound to a Reference context whose only force is a
     *  2D HertzForce on the host (the reads and samplers are 2D only).  Otherwise why, in
     *  words.  The steps themselves move all three axes: a 3D HertzForce runs as a 2D one. */
    std::string reportUnavailable() const;
    /** Fill, for the current instant (reduced units), positions and velocities (n x 2, x y
     *  per grain; v synchronous), forces (n x 2, or NaN where the context holds none at these
     *  positions and none is evaluated) and, with sums, the energy per grain (n) and out[7..12]
     *  below.  out (REPORT_VALUES): time, step, box x, box y, kinetic, potential (NaN where
     *  no forces are at hand), max |z| and |v_z|, contacts, largest overlap, contact stress
     *  xx, xy, yx, yy (the sum of r_a f_b), kinetic sum of m v_a v_b xx, xy, yx, yy, momentum
     *  x, y, smallest x, y, largest x, y of the positions (NaN left out), and the energy the
     *  damping has dissipated and the power it dissipates (getDissipatedEnergy,
     *  getDissipationRate; 0 without damping). */
    void readReport(bool sums, double* positions, double* velocities, double* forces,
                    double* energy, double* out);
    /** The current densities j_a(k_n) = N^(-1/2) sum_i v_ia e^(i k_n x_i), k_n = n k1 for
     *  n = 1 .. nk, with synchronous v (reduced units), without copying the arrays out:
     *  out[4 (n - 1) + c] for c = Re j_x, Im j_x, Re j_y, Im j_y, then time and step. */
    void readCurrents(double k1, int nk, double* out);
    /** From now on, take the currents of readCurrents (k1, nk) inside step() at every step
     *  that is a multiple of interval (after the current one), where the forces of that
     *  instant are at hand, and keep up to capacity rows of them for take().  Returns the
     *  sampler's handle. */
    int sampleCurrents(double k1, int nk, int interval, int capacity);
    /** The same for report rows: the REPORT_VALUES of readReport with the contact sums and,
     *  where bins.count > 0, binRow's profile (5 bins.count values) after them, x folded
     *  into the box where the System is periodic.  Every sampler due at a step shares one
     *  contact pass over the forces just evaluated. */
    int sampleReports(int interval, int capacity, const BinGrid& bins);
    /** Hand over a sampler's rows taken so far (oldest first) and, with current, the
     *  current instant's if its step is a multiple of the interval and it has no row yet
     *  (read as readCurrents and readReport do); at most capacity rows; returns how many.
     *  Throws if the sampler had to leave rows out (capacity reached), or there is none. */
    int take(int handle, bool current, double* out, int capacity);
    /** The doubles of one of a sampler's rows (4 nk + 2, or REPORT_VALUES + 5 bins.count).
     *  Throws if there is no such sampler. */
    int getSampleWidth(int handle) const;
    /** Whether the context it is bound to has a damped HertzForce (false before it is). */
    bool isDamped() const { return damper != nullptr; }
    /** The energy dissipated by the damping since the context was made or the last
     *  setDissipatedEnergy (K). */
    double getDissipatedEnergy() const { return dissipated; }
    void setDissipatedEnergy(double energy) { dissipated = energy; }
    /** The power the damping dissipates at the current instant (K/tau; from the velocities
     *  predicted in the step that ended there; 0 before any step). */
    double getDissipationRate() const { return dissipationRate; }
    /** The particles of the context it is bound to (0 before it is). */
    int getNumParticles() const { return (int) inverseMass.size(); }
protected:
    void initialize(OpenMM::ContextImpl& context) override;
    void cleanup() override;
    std::vector<std::string> getKernelNames() override { return {}; }
    double computeKineticEnergy() override;
    void createCheckpoint(std::ostream& stream) const override;
    void loadCheckpoint(std::istream& stream) override;
    bool kineticEnergyRequiresForce() const override { return !synchronous; }
private:
    std::vector<double> inverseMass, mass;
    std::vector<double> cosines, sines, vx, vy;  // readCurrents' per-grain buffers
    void* data = nullptr;  // the context's ReferencePlatform::PlatformData
    ForceMemo* memo = nullptr;  // the HertzForce whose State forces a step may reuse
    ContactSummer* summer = nullptr;  // the System's only force, when it is a HertzForce on the host
    ContactDamper* damper = nullptr;  // a damped HertzForce of the System
    StepThreads* stepThreads = nullptr;  // the HertzForce whose threads the loops share
    std::vector<OpenMM::Vec3> dampingForces, predicted;  // f_d at the current instant; v*
    std::vector<OpenMM::Vec3> heldPositions, heldVelocities;  // those of f_d, after a step() call
    double dissipated = 0, dissipationRate = 0;
    bool synchronous;
    struct Sampler {  // rows taken inside step() (sampleCurrents, sampleReports)
        bool currents = true, overflow = false;
        double k1 = 0;               // the currents' k_1 (1/sigma) and number of them
        int nk = 0;
        BinGrid bins;                // the report rows' bins (count 0: none)
        int interval = 1, capacity = 0, width = 0;
        long long through = 0;       // the last step with a row (taken or handed over)
        std::vector<double> rows;    // rows not handed over yet, width doubles each
    };
    std::vector<Sampler> samplers;
    std::vector<double> sampledEnergy;  // the energy per grain of a step's contact pass
    Sampler& addSampler(int interval, int capacity, int width);  // a new one, at its kind's defaults
    Sampler& samplerOf(int handle);
    bool sampleDue(const Sampler& sampler) const;  // a sampled step without a row yet
    void sampleIfDue();
    void sampleRow(Sampler& sampler, bool inStep, bool& summed, ContactSums& contacts,
                   double& potential, double* out);
    double sumContacts(bool inStep, ContactSums& contacts);
    GrainArrays grains() const;
    void reportValues(const GrainSums& sums, bool contactSums, const ContactSums& contacts,
                      double potential, double* out) const;
    void currentsRow(double k1, int nk, double* out);
    void updateForces(bool reuse, int groups);
    void dampedStep(double dt, int groups);
    bool dampingHeld(bool changed) const;
    void dampedForces(const std::vector<OpenMM::Vec3>& velocities, int groups);
    bool forcesAtPositions(bool evaluate);
};

} // namespace GranularPlugin

#endif
