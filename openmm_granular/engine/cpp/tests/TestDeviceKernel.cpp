/* The device kernel (platforms/common) against the host path on Reference: the same forces
 * and energy on OpenCL in double precision, open and periodic, and the force did run on the
 * device.  Skipped (CTest's code 77) where OpenMM has no working OpenCL platform, unless
 * GRANULAR_REQUIRE_OPENCL=1 (CI, with pocl) makes that a failure. */
#include "TestSupport.h"

#include "openmm/State.h"
#include "openmm/VerletIntegrator.h"

#include <cstdlib>
#include <map>
#include <memory>

using namespace GranularTest;
using GranularPlugin::HertzForce;
using OpenMM::Context;
using OpenMM::Platform;
using OpenMM::State;

namespace {

State stateOn(const Packing& p, bool periodic, const std::string& platform) {
    std::unique_ptr<OpenMM::System> system(makeSystem(p, new HertzForce(1.3, 2.5, 0.3, 1), periodic));
    OpenMM::VerletIntegrator integrator(0.001);
    std::map<std::string, std::string> properties;
    if (platform == "OpenCL")
        properties["Precision"] = "double";
    Context context(*system, integrator, Platform::getPlatformByName(platform), properties);
    context.setPositions(p.positions);
    return context.getState(State::Forces | State::Energy);
}

void deviceAgreesWithReference(bool periodic) {
    const Packing p = randomPacking(500, 0.95, 31);
    const int before = GranularPlugin::deviceKernelCount();
    const State device = stateOn(p, periodic, "OpenCL");
    GRANULAR_CHECK(GranularPlugin::deviceKernelCount() == before + 1, "the force did not run in the device kernel");
    const State host = stateOn(p, periodic, "Reference");
    checkClose(device.getPotentialEnergy(), host.getPotentialEnergy(), 1e-9, "energy on OpenCL");
    double largest = 0;
    for (const Vec3& f : host.getForces())
        largest = std::max(largest, std::sqrt(f.dot(f)));
    for (size_t i = 0; i < p.positions.size(); i++)
        for (int a = 0; a < 3; a++)
            checkClose(device.getForces()[i][a], host.getForces()[i][a], 1e-9 * largest,
                       "OpenCL force of grain " + std::to_string(i));
}

} // namespace

int main() {
    loadOpenMMPlugins();
    const char* required = std::getenv("GRANULAR_REQUIRE_OPENCL");
    const bool require = required != nullptr && std::string(required) == "1";
    std::string why;
    try {
        Platform::getPlatformByName("OpenCL");
        Platform::loadPluginLibrary(GRANULAR_OPENCL_LIBRARY);
        // a Context shows whether a device is there (pocl on the CPU in CI)
        const Packing p = randomPacking(4, 0.5, 1);
        stateOn(p, false, "OpenCL");
    }
    catch (const std::exception& error) {
        why = error.what();
    }
    if (!why.empty()) {
        std::printf("TestDeviceKernel: %s: no OpenCL platform to run on (%s)\n",
                    require ? "FAILED" : "skipped", why.c_str());
        return require ? 1 : SKIPPED;
    }
    return runTests("TestDeviceKernel", []() {
        deviceAgreesWithReference(false);
        deviceAgreesWithReference(true);
    });
}
