/* The kernel a GPU platform runs for HertzForce (see HertzForce.h).
 *
 * On Reference and CPU the force is computed by its CustomCPPForceImpl on the host.  On a
 * platform for which one of the device libraries (libGranularHertzOpenCL, ...CUDA, ...HIP)
 * has registered a factory for this kernel, HertzForceImpl hands the force to it instead,
 * so positions and forces stay on the device. */
#ifndef GRANULAR_HERTZ_KERNELS_H_
#define GRANULAR_HERTZ_KERNELS_H_

#include "HertzForce.h"
#include "openmm/KernelImpl.h"
#include "openmm/System.h"
#include "openmm/internal/ContextImpl.h"
#include <string>

namespace GranularPlugin {

class CalcGranularHertzForceKernel : public OpenMM::KernelImpl {
public:
    static std::string Name() { return "CalcGranularHertzForce"; }
    CalcGranularHertzForceKernel(std::string name, const OpenMM::Platform& platform)
        : OpenMM::KernelImpl(name, platform) {}
    /** Set up the device arrays and register the pair interaction. */
    virtual void initialize(const OpenMM::System& system, const HertzForce& force) = 0;
    /** The interaction itself runs in the platform's nonbonded kernel; this checks the box
     *  and returns the energy computed outside it (none). */
    virtual double execute(OpenMM::ContextImpl& context, bool includeForces, bool includeEnergy) = 0;
};

} // namespace GranularPlugin

#endif
