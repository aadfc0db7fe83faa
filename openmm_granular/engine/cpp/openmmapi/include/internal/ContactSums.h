/* What GranularVerletIntegrator asks of HertzForce's host implementation (HertzForceImpl,
 * platforms/host): the forces a State evaluation left behind (ForceMemo), the contact
 * sums of a report (ContactSums, ContactSummer) and the damping forces, which need the
 * velocities (ContactDamper).  Reduced units: lengths sigma, energies K. */
#ifndef GRANULAR_CONTACT_SUMS_H_
#define GRANULAR_CONTACT_SUMS_H_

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
 * are copied only for evaluations outside a step (one per report), never per step.  The
 * integrator's own evaluations then go straight into the context's force array
 * (evaluateInto). */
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
    /** The integrator's own evaluation, straight into the context's force array (the
     *  System's only force, on Reference): forces set to this force's at positions, as
     *  the context's evaluation would leave them (its zeroing and its sum of the force's
     *  array into the context's skipped, both serial); false, nothing done, where groups
     *  do not hold its group (the caller then asks the context). */
    virtual bool evaluateInto(OpenMM::ContextImpl& context, int groups,
                              const std::vector<OpenMM::Vec3>& positions,
                              std::vector<OpenMM::Vec3>& forces) = 0;
};

/** What the reporters need of the contacts, summed in one force evaluation (reduced units:
 * lengths sigma, energies K).  The pairs in contact are those with r < R_i + R_j, the
 * criterion (and arithmetic) of the Python path (openmm_granular.engine.reports.compiled_sums), so that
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
    /** The force's dimension (HertzForce::getDimension): the sums are those of 2D, in the
     *  plane, and the integrator reads reports natively for a 2D force only. */
    virtual int getDimension() const = 0;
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

/** The velocity-dependent part of a damped HertzForce (HertzForce::setDamping), which the
 * integrator adds inside its step: an OpenMM force sees the positions only, so the
 * integrator hands it the velocities, and the force computes the damping forces in the same
 * pass over its list as the elastic ones.  Reduced units: forces K/sigma, velocities
 * sigma/tau, power K/tau. */
class ContactDamper {
public:
    virtual ~ContactDamper() = default;
    /** Whether the force damps its contacts (a law other than NO_DAMPING). */
    virtual bool damps() const = 0;
    /** From now on each evaluation of the forces also sets damping (one entry a grain) to
     *  the damping force on each grain of its pairs in contact, with these velocities,
     *  until called with nullptr (both arrays stay the caller's). */
    virtual void dampWith(const std::vector<OpenMM::Vec3>* velocities,
                          std::vector<OpenMM::Vec3>* damping) = 0;
    /** The power the pairs dissipated in the last evaluation with damping: the sum over
     *  pairs of F_d (-dr/dt), >= 0. */
    virtual double lastDissipation() const = 0;
};

} // namespace GranularPlugin

#endif
