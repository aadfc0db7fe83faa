/* Registers CalcGranularHertzForceKernel with one GPU platform.  Compiled once per
 * platform library, with GRANULAR_DEVICE_OPENCL, GRANULAR_DEVICE_CUDA or
 * GRANULAR_DEVICE_HIP; OpenMM's Platform::loadPluginLibrary calls registerKernelFactories. */
#include "CommonHertzKernel.h"

#include "openmm/KernelFactory.h"
#include "openmm/OpenMMException.h"
#include "openmm/Platform.h"

#if defined(GRANULAR_DEVICE_OPENCL)
#include "openmm/opencl/OpenCLContext.h"
#include "openmm/opencl/OpenCLPlatform.h"
#define GRANULAR_PLATFORM "OpenCL"
typedef OpenMM::OpenCLPlatform::PlatformData GranularPlatformData;
#elif defined(GRANULAR_DEVICE_CUDA)
#include "openmm/cuda/CudaContext.h"
#include "openmm/cuda/CudaPlatform.h"
#define GRANULAR_PLATFORM "CUDA"
typedef OpenMM::CudaPlatform::PlatformData GranularPlatformData;
#elif defined(GRANULAR_DEVICE_HIP)
#include "openmm/hip/HipContext.h"
#include "openmm/hip/HipPlatform.h"
#define GRANULAR_PLATFORM "HIP"
typedef OpenMM::HipPlatform::PlatformData GranularPlatformData;
#else
#error "define GRANULAR_DEVICE_OPENCL, GRANULAR_DEVICE_CUDA or GRANULAR_DEVICE_HIP"
#endif

using namespace OpenMM;

namespace {

class HertzDeviceFactory : public KernelFactory {
public:
    KernelImpl* createKernelImpl(std::string name, const Platform& platform, ContextImpl& context) const override {
        if (name != GranularPlugin::CalcGranularHertzForceKernel::Name())
            throw OpenMMException("granular Hertz plugin: unknown kernel " + name);
        GranularPlatformData& data = *static_cast<GranularPlatformData*>(context.getPlatformData());
        if (data.contexts.size() != 1)
            throw OpenMMException("HertzForce runs on one device; set the platform's DeviceIndex "
                                  "to a single device");
        return new GranularPlugin::CommonCalcGranularHertzForceKernel(name, platform, *data.contexts[0]);
    }
};

} // namespace

extern "C" __attribute__((visibility("default"))) void registerPlatforms() {}

extern "C" __attribute__((visibility("default"))) void registerKernelFactories() {
    for (int i = 0; i < Platform::getNumPlatforms(); i++) {
        Platform& platform = Platform::getPlatform(i);
        if (platform.getName() == GRANULAR_PLATFORM)
            platform.registerKernelFactory(GranularPlugin::CalcGranularHertzForceKernel::Name(),
                                           new HertzDeviceFactory());
    }
}
