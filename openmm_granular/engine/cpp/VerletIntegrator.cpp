/* GranularVerletIntegrator and its XML serialization proxy.  See VerletIntegrator.h. */
#include "VerletIntegrator.h"

#include "openmm/OpenMMException.h"
#include "openmm/System.h"
#include "openmm/internal/ContextImpl.h"
#include "openmm/internal/ForceImpl.h"
#include "openmm/reference/ReferencePlatform.h"
#include "openmm/serialization/SerializationNode.h"
#include "openmm/serialization/SerializationProxy.h"

#include <cmath>
#include <typeinfo>

using namespace OpenMM;
using std::vector;

namespace GranularPlugin {

GranularVerletIntegrator::GranularVerletIntegrator(double stepSize, bool synchronous)
    : synchronous(synchronous) {
    if (!(stepSize > 0) || !std::isfinite(stepSize))
        throw OpenMMException("GranularVerletIntegrator: the step size must be finite and > 0");
    setStepSize(stepSize);
    setConstraintTolerance(1e-5);
}

void GranularVerletIntegrator::initialize(ContextImpl& contextRef) {
    if (owner != nullptr && &contextRef.getOwner() != owner)
        throw OpenMMException("This Integrator is already bound to a context");
    const std::string& name = contextRef.getPlatform().getName();
    if (name != "Reference" && name != "CPU")
        throw OpenMMException("GranularVerletIntegrator runs on the Reference and CPU platforms "
                              "only (got " + name + "); use openmm.VerletIntegrator there");
    const System& system = contextRef.getSystem();
    if (system.getNumConstraints() > 0)
        throw OpenMMException("GranularVerletIntegrator does not support constraints");
    for (int i = 0; i < system.getNumParticles(); i++)
        if (system.isVirtualSite(i))
            throw OpenMMException("GranularVerletIntegrator does not support virtual sites");
    context = &contextRef;
    owner = &contextRef.getOwner();
    // A reporter's State leaves the forces at the current positions behind: reuse them on
    // Reference when the HertzForce is the System's only force (see ForceMemo).
    memo = nullptr;
    if (name == "Reference" && system.getNumForces() == 1)
        for (ForceImpl* impl : contextRef.getForceImpls())
            if ((memo = dynamic_cast<ForceMemo*>(impl)) != nullptr) {
                memo->enableMemo();
                break;
            }
    data = contextRef.getPlatformData();
    inverseMass.resize(system.getNumParticles());
    for (int i = 0; i < system.getNumParticles(); i++) {
        double mass = system.getParticleMass(i);
        inverseMass[i] = mass == 0 ? 0.0 : 1.0 / mass;  // massless particles stay put
    }
}

void GranularVerletIntegrator::cleanup() {
    data = nullptr;
}

void GranularVerletIntegrator::step(int steps) {
    if (context == nullptr)
        throw OpenMMException("This Integrator is not bound to a context!");
    ReferencePlatform::PlatformData& d = *reinterpret_cast<ReferencePlatform::PlatformData*>(data);
    const double dt = getStepSize();
    const int n = (int) inverseMass.size();
    const int groups = getIntegrationForceGroups();
    const double kick = synchronous ? 0.5 * dt : dt;  // velocity Verlet kicks twice a step
    for (int s = 0; s < steps; s++) {
        const bool changed = context->updateContextState();
        // f(t): velocity Verlet keeps the last step's; either may reuse a State's at s = 0
        if (s == 0 || changed || !synchronous)
            updateForces(s == 0 && !changed, groups);
        vector<Vec3>& x = *d.positions;
        vector<Vec3>& v = *d.velocities;
        const vector<Vec3>& f = *d.forces;
        for (int i = 0; i < n; i++) {
            v[i] += f[i] * (kick * inverseMass[i]);
            x[i] += v[i] * dt;
        }
        if (synchronous) {
            updateForces(false, groups);  // f(t + dt), at the positions just made
            for (int i = 0; i < n; i++)
                v[i] += f[i] * (kick * inverseMass[i]);
        }
        d.time += dt;
        d.stepCount++;
    }
    if (synchronous && memo != nullptr && steps > 0)
        memo->remember(*context, *d.positions);  // the context's forces are those of x now
}

void GranularVerletIntegrator::updateForces(bool reuse, int groups) {
    // The forces at the current positions: those the context still holds (where reuse is
    // allowed and the force says so), else evaluated.
    ReferencePlatform::PlatformData& d = *reinterpret_cast<ReferencePlatform::PlatformData*>(data);
    if (reuse && memo != nullptr && memo->holds(*context, *d.positions, groups))
        return;
    if (memo != nullptr)
        memo->setStepping(true);
    context->calcForcesAndEnergy(true, false, groups);
    if (memo != nullptr)
        memo->setStepping(false);
}

double GranularVerletIntegrator::computeKineticEnergy() {
    if (synchronous) {
        ReferencePlatform::PlatformData& d = *reinterpret_cast<ReferencePlatform::PlatformData*>(data);
        double energy = 0;
        for (size_t i = 0; i < inverseMass.size(); i++)
            if (inverseMass[i] != 0)
                energy += (*d.velocities)[i].dot((*d.velocities)[i]) / inverseMass[i];
        return 0.5 * energy;
    }
    // v(t) = v(t - dt/2) + (dt/2) f(t)/m with the forces at the current positions
    ReferencePlatform::PlatformData& d = *reinterpret_cast<ReferencePlatform::PlatformData*>(data);
    const vector<Vec3>& v = *d.velocities;
    const vector<Vec3>& f = *d.forces;
    const double half = 0.5 * getStepSize();
    double energy = 0;
    for (size_t i = 0; i < inverseMass.size(); i++) {
        if (inverseMass[i] == 0)
            continue;
        const Vec3 u = v[i] + f[i] * (half * inverseMass[i]);
        energy += u.dot(u) / inverseMass[i];
    }
    return 0.5 * energy;
}

namespace {

class GranularVerletIntegratorProxy : public SerializationProxy {
public:
    GranularVerletIntegratorProxy() : SerializationProxy("GranularVerletIntegrator") {}
    void serialize(const void* object, SerializationNode& node) const {
        const GranularVerletIntegrator& integrator = *reinterpret_cast<const GranularVerletIntegrator*>(object);
        node.setIntProperty("version", 1);
        node.setDoubleProperty("stepSize", integrator.getStepSize());
        node.setIntProperty("synchronous", integrator.isSynchronous() ? 1 : 0);
        node.setIntProperty("integrationForceGroups", integrator.getIntegrationForceGroups());
    }
    void* deserialize(const SerializationNode& node) const {
        if (node.getIntProperty("version") != 1)
            throw OpenMMException("GranularVerletIntegrator: unsupported serialization version");
        GranularVerletIntegrator* integrator = new GranularVerletIntegrator(
            node.getDoubleProperty("stepSize"), node.getIntProperty("synchronous", 0) != 0);
        integrator->setIntegrationForceGroups(node.getIntProperty("integrationForceGroups", 0xFFFFFFFF));
        return integrator;
    }
};

} // namespace

} // namespace GranularPlugin

extern "C" __attribute__((visibility("default"))) void registerGranularVerletSerializationProxies() {
    SerializationProxy::registerProxy(typeid(GranularPlugin::GranularVerletIntegrator),
                                      new GranularPlugin::GranularVerletIntegratorProxy());
}

/* Registered when the library is loaded (Platform.loadPluginLibrary or dlopen). */
extern "C" void __attribute__((constructor)) granularVerletOnLoad() {
    registerGranularVerletSerializationProxies();
}
