/* Leapfrog Verlet for the host platforms (Reference, CPU), in one tight loop.
 *
 *     v(t + dt/2) = v(t - dt/2) + dt f(t)/m,     x(t + dt) = x(t) + dt v(t + dt/2),
 *
 * the same scheme and the same velocity convention as openmm.VerletIntegrator (a State's
 * velocities lag its positions by dt/2), without the per-particle overhead of OpenMM's
 * reference implementation (which supports constraints; this one refuses them).  It works
 * directly on the ReferencePlatform's arrays, which both the Reference and the CPU
 * platform keep, and refuses any other platform.  Python creates it through its XML
 * serialization proxy (type "GranularVerletIntegrator").
 */
#ifndef GRANULAR_VERLET_INTEGRATOR_H_
#define GRANULAR_VERLET_INTEGRATOR_H_

#include "HertzForce.h"
#include "openmm/Integrator.h"
#include <vector>

namespace GranularPlugin {

class GranularVerletIntegrator : public OpenMM::Integrator {
public:
    explicit GranularVerletIntegrator(double stepSize);
    void step(int steps) override;
    double getVelocityTimeOffset() const override { return 0.5 * getStepSize(); }
protected:
    void initialize(OpenMM::ContextImpl& context) override;
    void cleanup() override;
    std::vector<std::string> getKernelNames() override { return {}; }
    double computeKineticEnergy() override;
    bool kineticEnergyRequiresForce() const override { return true; }
private:
    std::vector<double> inverseMass;
    void* data = nullptr;  // the context's ReferencePlatform::PlatformData
    ForceMemo* memo = nullptr;  // the HertzForce whose State forces a step may reuse
};

} // namespace GranularPlugin

#endif
