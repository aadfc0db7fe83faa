/* GranularVerletIntegrator and its XML serialization proxy.  See VerletIntegrator.h. */
#include "VerletIntegrator.h"

#include "openmm/OpenMMException.h"
#include "openmm/System.h"
#include "openmm/internal/ContextImpl.h"
#include "openmm/internal/ForceImpl.h"
#include "openmm/reference/ReferencePlatform.h"
#include "openmm/serialization/SerializationNode.h"
#include "openmm/serialization/SerializationProxy.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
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
    // The same force sums the contacts of a report (readReport).
    memo = nullptr;
    summer = nullptr;
    if (name == "Reference" && system.getNumForces() == 1)
        for (ForceImpl* impl : contextRef.getForceImpls())
            if ((memo = dynamic_cast<ForceMemo*>(impl)) != nullptr) {
                memo->enableMemo();
                summer = dynamic_cast<ContactSummer*>(impl);
                break;
            }
    data = contextRef.getPlatformData();
    inverseMass.resize(system.getNumParticles());
    mass.resize(system.getNumParticles());
    for (int i = 0; i < system.getNumParticles(); i++) {
        mass[i] = system.getParticleMass(i);
        inverseMass[i] = mass[i] == 0 ? 0.0 : 1.0 / mass[i];  // massless particles stay put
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

std::string GranularVerletIntegrator::reportUnavailable() const {
    if (context == nullptr || data == nullptr)
        return "the integrator is not bound to a context";
    if (context->getPlatform().getName() != "Reference")
        return "reports are read from the Reference platform's arrays only (got "
               + context->getPlatform().getName() + ")";
    if (summer == nullptr || memo == nullptr)
        return "the System's only force must be a HertzForce on the host";
    return "";
}

void GranularVerletIntegrator::readReport(bool sums, double* positionsOut, double* velocitiesOut,
                                          double* forcesOut, double* energy, double* out) {
    const std::string why = reportUnavailable();
    if (!why.empty())
        throw OpenMMException("GranularVerletIntegrator: " + why);
    ReferencePlatform::PlatformData& d = *reinterpret_cast<ReferencePlatform::PlatformData*>(data);
    const int groups = getIntegrationForceGroups();
    const int n = (int) inverseMass.size();
    // f(t) at the current positions: evaluated outside a step, so that the force remembers
    // it and the next step reuses it (ForceMemo), unless the context already holds it.
    double potential = NAN;
    ContactSums contacts;
    bool forcesHere = true;
    if (sums) {
        contacts.particleEnergy = energy;
        summer->sumContacts(&contacts);
        try {
            potential = context->calcForcesAndEnergy(true, true, groups);
        }
        catch (...) {
            summer->sumContacts(nullptr);
            throw;
        }
        summer->sumContacts(nullptr);
    }
    else  // v(t) of velocity Verlet needs no forces: NaN if none is at hand, as a State's
        forcesHere = forcesAtPositions(!synchronous);
    const vector<Vec3>& x = *d.positions;
    const vector<Vec3>& v = *d.velocities;
    const vector<Vec3>& f = *d.forces;
    const double lag = synchronous ? 0.0 : 0.5 * getStepSize();
    // the kinetic energy in independent partial sums (grain parity, component), in
    // registers: one chain of dependent additions would cost more than the rest of the read
    const double missing = forcesHere ? 1.0 : NAN;
    auto one = [&](int i, double& kx, double& ky, double& zMax) {
        const double ux = v[i][0] + lag * f[i][0] * inverseMass[i];
        const double uy = v[i][1] + lag * f[i][1] * inverseMass[i];
        positionsOut[2 * i] = x[i][0];
        positionsOut[2 * i + 1] = x[i][1];
        velocitiesOut[2 * i] = ux;
        velocitiesOut[2 * i + 1] = uy;
        forcesOut[2 * i] = f[i][0] * missing;
        forcesOut[2 * i + 1] = f[i][1] * missing;
        kx += mass[i] * ux * ux;
        ky += mass[i] * uy * uy;
        zMax = std::max(zMax, std::max(std::fabs(x[i][2]), std::fabs(v[i][2])));
    };
    double k0 = 0, k1 = 0, k2 = 0, k3 = 0, z0 = 0, z1 = 0;
    int i = 0;
    for (; i + 1 < n; i += 2) {
        one(i, k0, k1, z0);
        one(i + 1, k2, k3, z1);
    }
    if (i < n)
        one(i, k0, k1, z0);
    const double kinetic = 0.5 * ((k0 + k2) + (k1 + k3));
    Vec3 a, b, c;
    context->getPeriodicBoxVectors(a, b, c);
    const double values[] = {d.time, (double) d.stepCount, a[0], b[1], kinetic, potential,
                             std::max(z0, z1),
                             sums ? (double) contacts.contacts : NAN, sums ? contacts.maxOverlap : NAN,
                             contacts.stress[0], contacts.stress[1], contacts.stress[2], contacts.stress[3]};
    std::copy(values, values + 13, out);
}

bool GranularVerletIntegrator::forcesAtPositions(bool evaluate) {
    // f(t) at the current positions: those the context holds, or (if evaluate) evaluated
    // outside a step, so that the force remembers them and the next step reuses them.
    ReferencePlatform::PlatformData& d = *reinterpret_cast<ReferencePlatform::PlatformData*>(data);
    const int groups = getIntegrationForceGroups();
    if (memo->holds(*context, *d.positions, groups))
        return true;
    if (!evaluate)
        return false;
    context->calcForcesAndEnergy(true, false, groups);
    return true;
}

namespace {

/* e^(2 pi i m / T) for m = -T/2 .. T/2 (T = 1024), from libm once: the table of phase(). */
const int TABLE = 1024;
struct PhaseTable {
    double c[TABLE + 1], s[TABLE + 1];
    PhaseTable() {
        for (int m = 0; m <= TABLE; m++) {
            c[m] = std::cos(2.0 * M_PI * (m - TABLE / 2) / TABLE);
            s[m] = std::sin(2.0 * M_PI * (m - TABLE / 2) / TABLE);
        }
    }
};
const PhaseTable phaseTable;

/* cos and sin of 2 pi x / period: a table entry times e^(i delta), |delta| <= pi/T, by its
 * Taylor series to delta^5 (truncation below 1e-18), as engine/observables.py's _phases
 * (rounding by floor(u + 1/2), which vectorises, where Python rounds half to even: the two
 * reductions differ only at exact halves, to the same phase). */
inline void phase(double x, double period, double& c, double& s) {
    double u = x / period;
    u -= std::floor(u + 0.5);
    const double m = std::floor(u * TABLE + 0.5);
    const double d = 2.0 * M_PI * (u - m / TABLE);
    const double d2 = d * d;
    const double cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0)));
    const double sd = d * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0)));
    const int k = (int) m + TABLE / 2;
    c = phaseTable.c[k] * cd - phaseTable.s[k] * sd;
    s = phaseTable.s[k] * cd + phaseTable.c[k] * sd;
}

} // namespace

void GranularVerletIntegrator::readCurrents(double k1, int nk, double* out) {
    const std::string why = reportUnavailable();
    if (!why.empty())
        throw OpenMMException("GranularVerletIntegrator: " + why);
    if (!(k1 > 0) || !std::isfinite(k1) || nk < 1)
        throw OpenMMException("GranularVerletIntegrator: the currents need k1 > 0 and nk >= 1");
    ReferencePlatform::PlatformData& d = *reinterpret_cast<ReferencePlatform::PlatformData*>(data);
    if (!synchronous)
        forcesAtPositions(true);
    const vector<Vec3>& x = *d.positions;
    const vector<Vec3>& v = *d.velocities;
    const vector<Vec3>& f = *d.forces;
    const double lag = synchronous ? 0.0 : 0.5 * getStepSize();
    const double period = 2.0 * M_PI / k1;
    const int n = (int) inverseMass.size();
    // e^(i k1 x) and v(t) of every grain first (simple loops, vectorised), then
    // e^(i n k1 x) by the recurrence over n, block by block of grains
    cosines.resize(n);
    sines.resize(n);
    vx.resize(n);
    vy.resize(n);
    double* cs = cosines.data();
    double* sn = sines.data();
#pragma omp simd
    for (int i = 0; i < n; i++)
        phase(x[i][0], period, cs[i], sn[i]);
    for (int i = 0; i < n; i++) {
        vx[i] = v[i][0] + lag * f[i][0] * inverseMass[i];
        vy[i] = v[i][1] + lag * f[i][1] * inverseMass[i];
    }
    // blocks of grains whose e^(i n k1 x) stay in the L1 cache; within a block, each row n
    // is one SIMD reduction over the grains (reassociated there, as numba's fastmath does)
    const int BLOCK = 256;
    vector<double> sums((size_t) nk * 4, 0.0);
    double re[BLOCK], im[BLOCK];
    for (int first = 0; first < n; first += BLOCK) {
        const int m = std::min(BLOCK, n - first);
        const double* c = cosines.data() + first;
        const double* s = sines.data() + first;
        const double* wx = vx.data() + first;
        const double* wy = vy.data() + first;
        std::copy(c, c + m, re);
        std::copy(s, s + m, im);
        for (int row = 0; row < nk; row++) {
            double ax = 0, bx = 0, ay = 0, by = 0;
#pragma omp simd reduction(+ : ax, bx, ay, by)
            for (int g = 0; g < m; g++) {
                ax += wx[g] * re[g];
                bx += wx[g] * im[g];
                ay += wy[g] * re[g];
                by += wy[g] * im[g];
                const double t = re[g] * c[g] - im[g] * s[g];
                im[g] = re[g] * s[g] + im[g] * c[g];
                re[g] = t;
            }
            sums[4 * row] += ax;
            sums[4 * row + 1] += bx;
            sums[4 * row + 2] += ay;
            sums[4 * row + 3] += by;
        }
    }
    const double norm = n > 0 ? 1.0 / std::sqrt((double) n) : 0.0;
    for (int row = 0; row < nk; row++)
        for (int component = 0; component < 4; component++)
            out[4 * row + component] = sums[4 * row + component] * norm;
    out[4 * nk] = d.time;
    out[4 * nk + 1] = (double) d.stepCount;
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

/* The host read of a report (GranularVerletIntegrator::readReport), for Python's ctypes:
 * integrator is the address of the OpenMM::Integrator (SWIG's `this`).  Returns 0, or 1
 * with the reason in error (error_size bytes). */
extern "C" __attribute__((visibility("default"))) int granularReadReport(
        void* integrator, int sums, double* positions, double* velocities, double* forces,
        double* energy, double* out, char* error, int errorSize) {
    try {
        auto* verlet = dynamic_cast<GranularPlugin::GranularVerletIntegrator*>(static_cast<Integrator*>(integrator));
        if (verlet == nullptr)
            throw OpenMMException("not the plugin's GranularVerletIntegrator");
        verlet->readReport(sums != 0, positions, velocities, forces, energy, out);
        return 0;
    }
    catch (const std::exception& e) {
        std::snprintf(error, errorSize, "%s", e.what());
        return 1;
    }
}

/* The current densities (GranularVerletIntegrator::readCurrents), as granularReadReport. */
extern "C" __attribute__((visibility("default"))) int granularReadCurrents(
        void* integrator, double k1, int nk, double* out, char* error, int errorSize) {
    try {
        auto* verlet = dynamic_cast<GranularPlugin::GranularVerletIntegrator*>(static_cast<Integrator*>(integrator));
        if (verlet == nullptr)
            throw OpenMMException("not the plugin's GranularVerletIntegrator");
        verlet->readCurrents(k1, nk, out);
        return 0;
    }
    catch (const std::exception& e) {
        std::snprintf(error, errorSize, "%s", e.what());
        return 1;
    }
}

/* Whether granularReadReport can run for this integrator: 0, or 1 with the reason. */
extern "C" __attribute__((visibility("default"))) int granularReportUnavailable(
        void* integrator, char* error, int errorSize) {
    auto* verlet = dynamic_cast<GranularPlugin::GranularVerletIntegrator*>(static_cast<Integrator*>(integrator));
    const std::string why = verlet == nullptr ? "not the plugin's GranularVerletIntegrator"
                                              : verlet->reportUnavailable();
    std::snprintf(error, errorSize, "%s", why.c_str());
    return why.empty() ? 0 : 1;
}

/* Registered when the library is loaded (Platform.loadPluginLibrary or dlopen). */
extern "C" void __attribute__((constructor)) granularVerletOnLoad() {
    registerGranularVerletSerializationProxies();
}
