/* The plugin's serialization proxies, registered with OpenMM's SerializationProxy when the
 * library is loaded (Platform.loadPluginLibrary or dlopen), as OpenMM's own plugins do: then
 * openmm.XmlSerializer serializes and deserializes HertzForce and GranularVerletIntegrator. */
#include "GranularVerletIntegrator.h"
#include "GranularVerletIntegratorProxy.h"
#include "HertzForce.h"
#include "HertzForceProxy.h"

#include "openmm/serialization/SerializationProxy.h"

#include <typeinfo>

using namespace OpenMM;

extern "C" __attribute__((visibility("default"))) void registerGranularSerializationProxies() {
    SerializationProxy::registerProxy(typeid(GranularPlugin::HertzForce), new GranularPlugin::HertzForceProxy());
    SerializationProxy::registerProxy(typeid(GranularPlugin::GranularVerletIntegrator),
                                      new GranularPlugin::GranularVerletIntegratorProxy());
}

extern "C" void __attribute__((constructor)) granularOnLoad() {
    registerGranularSerializationProxies();
}
