/* HertzForce and GranularVerletIntegrator through OpenMM's public XmlSerializer: every
 * parameter comes back, and a System written and read again gives the same forces. */
#include "GranularVerletIntegrator.h"
#include "TestSupport.h"

#include "openmm/State.h"
#include "openmm/VerletIntegrator.h"
#include "openmm/serialization/XmlSerializer.h"

#include <memory>
#include <sstream>

using namespace GranularTest;
using GranularPlugin::GranularVerletIntegrator;
using GranularPlugin::HertzForce;
using OpenMM::XmlSerializer;

namespace {

void forceRoundTrip() {
    HertzForce force(2.0, 2.2, 0.25, 3);
    force.setName("HertzContact");
    force.setForceGroup(3);
    force.setUsesPeriodicBoundaryConditions(true);
    force.setUsesDeviceKernel(false);
    for (double r : {0.5, 0.45, 0.625})
        force.addParticle(r);
    std::stringstream stream;
    XmlSerializer::serialize<OpenMM::Force>(&force, "Force", stream);
    GRANULAR_CHECK(stream.str().find("type=\"HertzForce\"") != std::string::npos, stream.str());
    std::unique_ptr<OpenMM::Force> read(XmlSerializer::deserialize<OpenMM::Force>(stream));
    const HertzForce* copy = dynamic_cast<const HertzForce*>(read.get());
    GRANULAR_CHECK(copy != nullptr, "the XML did not come back as a HertzForce");
    GRANULAR_CHECK(copy->getK() == 2.0 && copy->getAlpha() == 2.2 && copy->getSkin() == 0.25
                   && copy->getThreads() == 3, "K, alpha, skin or threads changed");
    GRANULAR_CHECK(copy->getName() == "HertzContact" && copy->getForceGroup() == 3, "name or group changed");
    GRANULAR_CHECK(copy->usesPeriodicBoundaryConditions() && !copy->usesDeviceKernel(), "flags changed");
    GRANULAR_CHECK(copy->getNumParticles() == 3 && copy->getParticleRadius(2) == 0.625, "radii changed");
}

void integratorRoundTrip() {
    for (bool synchronous : {false, true}) {
        GranularVerletIntegrator integrator(0.0125, synchronous);
        integrator.setIntegrationForceGroups(5);
        std::stringstream stream;
        XmlSerializer::serialize<OpenMM::Integrator>(&integrator, "Integrator", stream);
        std::unique_ptr<OpenMM::Integrator> read(XmlSerializer::deserialize<OpenMM::Integrator>(stream));
        const GranularVerletIntegrator* copy = dynamic_cast<const GranularVerletIntegrator*>(read.get());
        GRANULAR_CHECK(copy != nullptr, "the XML did not come back as a GranularVerletIntegrator");
        GRANULAR_CHECK(copy->getStepSize() == 0.0125 && copy->isSynchronous() == synchronous
                       && copy->getIntegrationForceGroups() == 5, "step size, form or groups changed");
    }
}

void systemRoundTripGivesTheSameForces() {
    const Packing p = randomPacking(120, 0.95, 21);
    std::unique_ptr<OpenMM::System> system(makeSystem(p, new HertzForce(1.0, 2.5, 0.3, 1), true));
    std::stringstream stream;
    XmlSerializer::serialize<OpenMM::System>(system.get(), "System", stream);
    std::unique_ptr<OpenMM::System> copy(XmlSerializer::deserialize<OpenMM::System>(stream));
    std::vector<std::vector<Vec3>> forces;
    for (OpenMM::System* s : {system.get(), copy.get()}) {
        OpenMM::VerletIntegrator integrator(0.001);
        OpenMM::Context context(*s, integrator, OpenMM::Platform::getPlatformByName("Reference"));
        context.setPositions(p.positions);
        forces.push_back(context.getState(OpenMM::State::Forces).getForces());
    }
    for (size_t i = 0; i < p.positions.size(); i++)
        GRANULAR_CHECK(forces[0][i] == forces[1][i], "the read System's force on " << i << " differs");
}

} // namespace

int main() {
    return runTests("TestSerialization", []() {
        forceRoundTrip();
        integratorRoundTrip();
        systemRoundTripGivesTheSameForces();
    });
}
