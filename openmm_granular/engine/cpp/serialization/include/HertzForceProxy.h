/* The XML serialization proxy of HertzForce (type "HertzForce", version 1): what
 * openmm.XmlSerializer writes and reads for it (reduced units: K in K, radii and skin in
 * sigma). */
#ifndef GRANULAR_HERTZ_FORCE_PROXY_H_
#define GRANULAR_HERTZ_FORCE_PROXY_H_

#include "openmm/serialization/SerializationProxy.h"

namespace GranularPlugin {

class HertzForceProxy : public OpenMM::SerializationProxy {
public:
    HertzForceProxy();
    void serialize(const void* object, OpenMM::SerializationNode& node) const override;
    void* deserialize(const OpenMM::SerializationNode& node) const override;
};

} // namespace GranularPlugin

#endif
