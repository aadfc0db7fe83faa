/* GranularVerletIntegratorProxy: see GranularVerletIntegratorProxy.h. */
#include "GranularVerletIntegratorProxy.h"
#include "GranularVerletIntegrator.h"

#include "openmm/OpenMMException.h"
#include "openmm/serialization/SerializationNode.h"

using namespace OpenMM;

namespace GranularPlugin {

GranularVerletIntegratorProxy::GranularVerletIntegratorProxy()
    : SerializationProxy("GranularVerletIntegrator") {}

void GranularVerletIntegratorProxy::serialize(const void* object, SerializationNode& node) const {
    const GranularVerletIntegrator& integrator = *static_cast<const GranularVerletIntegrator*>(object);
    node.setIntProperty("version", 1);
    node.setDoubleProperty("stepSize", integrator.getStepSize());
    node.setIntProperty("synchronous", integrator.isSynchronous() ? 1 : 0);
    node.setIntProperty("integrationForceGroups", integrator.getIntegrationForceGroups());
}

void* GranularVerletIntegratorProxy::deserialize(const SerializationNode& node) const {
    if (node.getIntProperty("version") != 1)
        throw OpenMMException("GranularVerletIntegrator: unsupported serialization version");
    GranularVerletIntegrator* integrator = new GranularVerletIntegrator(
        node.getDoubleProperty("stepSize"), node.getIntProperty("synchronous", 0) != 0);
    integrator->setIntegrationForceGroups(node.getIntProperty("integrationForceGroups", 0xFFFFFFFF));
    return integrator;
}

} // namespace GranularPlugin
