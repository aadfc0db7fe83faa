/* The XML serialization proxy of GranularVerletIntegrator (type
 * "GranularVerletIntegrator", version 1: its step size in tau, its form and force groups). */
#ifndef GRANULAR_VERLET_INTEGRATOR_PROXY_H_
#define GRANULAR_VERLET_INTEGRATOR_PROXY_H_

#include "openmm/serialization/SerializationProxy.h"

namespace GranularPlugin {

class GranularVerletIntegratorProxy : public OpenMM::SerializationProxy {
public:
    GranularVerletIntegratorProxy();
    void serialize(const void* object, OpenMM::SerializationNode& node) const override;
    void* deserialize(const OpenMM::SerializationNode& node) const override;
};

} // namespace GranularPlugin

#endif
