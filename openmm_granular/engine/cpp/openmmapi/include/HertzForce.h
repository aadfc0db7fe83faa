/* One-sided Hertz contacts between disks (2D) or spheres (3D), as a native OpenMM force.
 *
 *     V(r) = K (max(0, s_ij - r) / s_ij)^alpha,   s_ij = R_i + R_j,
 *
 * the same law as openmm_granular.engine.law.forces.hertz_force (a CustomNonbondedForce), computed
 * in C++ with a Verlet neighbour list built from a grid of cells: in the xy plane for a 2D
 * force (setDimension(2), the default: every grain at z = 0), in space for a 3D one
 * (setDimension(3)).  Reduced units: lengths in sigma (mean diameter), energies in K.
 *
 * The force is a CustomCPPForceImpl, so OpenMM runs it on every platform: Reference and
 * CPU on the host, directly; on OpenCL, CUDA and HIP it runs on the device when the
 * platform's device library (HertzKernels.h) is loaded and usesDeviceKernel() is true,
 * else positions go to the host and forces back every step.  Its host implementation is
 * platforms/host (HertzForceImpl), the device kernel platforms/common, its XML
 * serialization proxy (type "HertzForce") serialization/.  Python creates it through the
 * SWIG wrapper (python/granularplugin.i), or through OpenMM's public XmlSerializer where
 * the wrapper was not built.
 *
 * A normal damping (setDamping: viscoelastic or a linear dashpot, internal/HertzPair.h)
 * is a velocity-dependent force, which an OpenMM force cannot see: the plugin's velocity
 * Verlet (GranularVerletIntegrator, synchronous) adds it inside its step, on Reference and
 * CPU.  A Context with a damped HertzForce and any other integrator or platform is
 * refused (never run elastic in silence).
 */
#ifndef GRANULAR_HERTZ_FORCE_H_
#define GRANULAR_HERTZ_FORCE_H_

#include "openmm/Force.h"
#include <vector>

namespace GranularPlugin {

/** How many Contexts of this process have run a HertzForce in a device kernel (one is
 *  counted when its force goes to the device rather than the host path). */
int deviceKernelCount();

class HertzForce : public OpenMM::Force {
public:
    /** K: energy scale (K); alpha: exponent (>= 2); skin: neighbour-list skin (sigma);
     *  threads: threads of the step (1: serial; the pair loop, the list's checks and
     *  GranularVerletIntegrator's loops; one below 1000 grains a thread, or where another
     *  job holds the cores: internal/Workers.h), the results
     *  those of one thread to the bit for any count. */
    explicit HertzForce(double K = 1.0, double alpha = 2.5, double skin = 0.3, int threads = 1);
    int addParticle(double radius);
    int getNumParticles() const { return (int) radii.size(); }
    double getParticleRadius(int index) const;
    double getK() const { return K; }
    double getAlpha() const { return alpha; }
    double getSkin() const { return skin; }
    int getThreads() const { return threads; }
    void setUsesPeriodicBoundaryConditions(bool periodic) { this->periodic = periodic; }
    bool usesPeriodicBoundaryConditions() const override { return periodic; }
    /** Whether a GPU platform may run the force in its device kernel (default true). */
    void setUsesDeviceKernel(bool use) { device = use; }
    bool usesDeviceKernel() const { return device; }
    /** The contacts' normal damping: law NO_DAMPING, VISCOELASTIC (coefficient A, in tau)
     *  or DASHPOT (coefficient gamma, in m/tau), see internal/HertzPair.h; clipped keeps
     *  the total normal force of a contact >= 0.  Default: none. */
    void setDamping(int law, double coefficient, bool clipped = true);
    int getDampingLaw() const { return dampingLaw; }
    double getDampingCoefficient() const { return dampingCoefficient; }
    bool getDampingClipped() const { return dampingClipped; }
    /** The packing's dimension: 2 (disks in the plane z = 0, the default: the cell grid in
     *  the plane, the box's third vector along z) or 3 (spheres in space: a cell grid in
     *  space, any reduced box).  The pair loop, the damping, the threads and the device
     *  kernel are the same in both; the integrator's native report reads
     *  (GranularVerletIntegrator::readReport and its samplers) are 2D only. */
    void setDimension(int dimension);
    int getDimension() const { return dimension; }
protected:
    OpenMM::ForceImpl* createImpl() const override;
private:
    double K, alpha, skin;
    int threads;
    bool periodic, device;
    int dampingLaw = 0;
    double dampingCoefficient = 0;
    bool dampingClipped = true;
    int dimension = 2;
    std::vector<double> radii;
};

} // namespace GranularPlugin

#endif
