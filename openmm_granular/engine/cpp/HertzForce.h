/* One-sided Hertz contacts between disks, as a native OpenMM force.
 *
 *     V(r) = K (max(0, s_ij - r) / s_ij)^alpha,   s_ij = R_i + R_j,
 *
 * the same law as openmm_granular.forces.hertz_force (a CustomNonbondedForce), computed
 * in C++ with a Verlet neighbour list built from a cell grid in the xy plane.  Reduced
 * units: lengths in sigma (mean diameter), energies in K.
 *
 * The force is a CustomCPPForceImpl, so OpenMM runs it on every platform: Reference and
 * CPU on the host, directly; on OpenCL, CUDA and HIP it runs on the device when the
 * platform's device library (HertzKernels.h) is loaded and usesDeviceKernel() is true,
 * else positions go to the host and forces back every step.  Python creates it through
 * the SWIG wrapper (python/granularplugin.i); its XML serialization proxy (type
 * "HertzForce") keeps it in OpenMM's XmlSerializer.
 */
#ifndef GRANULAR_HERTZ_FORCE_H_
#define GRANULAR_HERTZ_FORCE_H_

#include "openmm/Force.h"
#include "openmm/Vec3.h"
#include <vector>

namespace OpenMM { class ContextImpl; }

namespace GranularPlugin {

/** The force evaluation a State left behind, for the plugin's leapfrog on Reference.
 *
 * A reporter's State with forces (synchronous velocities need f(t)) costs one force
 * evaluation at the positions the next step evaluates again.  The force remembers the
 * positions and box of an evaluation made outside a step; the integrator asks holds()
 * before its first evaluation of a step() call and skips it when the context's force
 * array still holds those forces: the same positions and box to the bit, no evaluation
 * since, and the force the System's only one (checked by the integrator).  Positions
 * are copied only for evaluations outside a step (one per report), never per step. */
class ForceMemo {
public:
    virtual ~ForceMemo() = default;
    /** Start remembering (the integrator that will ask calls this once). */
    virtual void enableMemo() = 0;
    /** Bracket the integrator's own evaluations (those are not remembered). */
    virtual void setStepping(bool stepping) = 0;
    /** The integrator's own last evaluation was at these positions (copied once per step()). */
    virtual void remember(OpenMM::ContextImpl& context, const std::vector<OpenMM::Vec3>& positions) = 0;
    /** Whether the context's forces are this force's at these positions, for these groups. */
    virtual bool holds(OpenMM::ContextImpl& context, const std::vector<OpenMM::Vec3>& positions,
                       int groups) const = 0;
    /** The potential energy (K) of this force's last evaluation, whose forces holds() and
     *  remember() speak of (every evaluation sums it, asked for or not). */
    virtual double lastEnergy() const = 0;
};

/** What the reporters need of the contacts, summed in one force evaluation (reduced units:
 * lengths sigma, energies K).  The pairs in contact are those with r < R_i + R_j, the
 * criterion (and arithmetic) of the Python path (openmm_granular.engine.fastpath), so that
 * both count the same contacts. */
struct ContactSums {
    double* particleEnergy = nullptr;  // n entries: each pair's V, half to each grain (K)
    double stress[4] = {0, 0, 0, 0};   // sum of r_ij,a f_ij,b over pairs: xx, xy, yx, yy (K);
                                       // r_ij = r_j - r_i, f_ij the force on j
    long contacts = 0;                 // pairs with overlap > 0
    double maxOverlap = 0;             // largest delta_ij / (R_i + R_j), 0 if none
};

/** A force that can sum its contacts while it evaluates (the host read of a report). */
class ContactSummer {
public:
    virtual ~ContactSummer() = default;
    /** The next evaluations also fill sums (a pass of their own after the forces); nullptr stops. */
    virtual void sumContacts(ContactSums* sums) = 0;
    /** Fill sums at these positions without evaluating the forces again, where the context
     *  holds this force's forces at them (ForceMemo::holds: the list is built for them);
     *  false, sums untouched, where it does not. */
    virtual bool sumHeld(OpenMM::ContextImpl& context, const std::vector<OpenMM::Vec3>& positions,
                         int groups, ContactSums& sums) = 0;
    /** Fill sums over the list of the last evaluation, which the caller knows was made at
     *  these positions (inside a step, just after it): no check, no evaluation; false,
     *  sums untouched, where the force has no host list (on a device). */
    virtual bool sumListed(const std::vector<OpenMM::Vec3>& positions, ContactSums& sums) = 0;
};

/** How many Contexts of this process have run a HertzForce in a device kernel (one is
 *  counted when its force goes to the device rather than the host path). */
int deviceKernelCount();

class HertzForce : public OpenMM::Force {
public:
    /** K: energy scale (K); alpha: exponent (>= 2); skin: neighbour-list skin (sigma);
     *  threads: threads of the pair loop (1: serial). */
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
protected:
    OpenMM::ForceImpl* createImpl() const override;
private:
    double K, alpha, skin;
    int threads;
    bool periodic, device;
    std::vector<double> radii;
};

} // namespace GranularPlugin

#endif
