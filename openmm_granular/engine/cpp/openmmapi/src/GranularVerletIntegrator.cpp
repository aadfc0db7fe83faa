/* GranularVerletIntegrator: the steps, the reads and the samplers of the reports.  See
 * GranularVerletIntegrator.h; Python reaches them through the SWIG wrapper (python/). */
#include "GranularVerletIntegrator.h"
#include "internal/Workers.h"

#include "openmm/OpenMMException.h"
#include "openmm/System.h"
#include "openmm/internal/ContextImpl.h"
#include "openmm/internal/ForceImpl.h"
#include "openmm/reference/ReferencePlatform.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <istream>
#include <ostream>

using namespace OpenMM;
using std::vector;

namespace GranularPlugin {

namespace {

/* The arrays of the context the integrator is bound to (Reference and CPU keep them in a
 * ReferencePlatform::PlatformData, which the header keeps as void*): the one cast. */
inline ReferencePlatform::PlatformData& arraysOf(void* data) {
    return *static_cast<ReferencePlatform::PlatformData*>(data);
}

} // namespace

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
    damper = nullptr;
    heldPositions.clear();
    heldVelocities.clear();
    for (ForceImpl* impl : contextRef.getForceImpls()) {  // the damped HertzForce, if any
        ContactDamper* candidate = dynamic_cast<ContactDamper*>(impl);
        if (candidate != nullptr && candidate->damps()) {
            if (damper != nullptr)
                throw OpenMMException("GranularVerletIntegrator: one damped HertzForce a System");
            if (!synchronous)  // HertzForceImpl refuses it too, with the platform's name
                throw OpenMMException("GranularVerletIntegrator: a damped HertzForce needs its "
                                      "velocity Verlet (synchronous)");
            damper = candidate;
        }
    }
    if (name == "Reference" && system.getNumForces() == 1)
        for (ForceImpl* impl : contextRef.getForceImpls())
            if ((memo = dynamic_cast<ForceMemo*>(impl)) != nullptr) {
                memo->enableMemo();
                summer = dynamic_cast<ContactSummer*>(impl);
                break;
            }
    stepThreads = nullptr;  // the force whose threads the step's loops share, if any
    for (ForceImpl* impl : contextRef.getForceImpls())
        if ((stepThreads = dynamic_cast<StepThreads*>(impl)) != nullptr)
            break;
    data = contextRef.getPlatformData();
    dampingForces.assign(damper != nullptr ? system.getNumParticles() : 0, Vec3());
    predicted.assign(dampingForces.size(), Vec3());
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
    ReferencePlatform::PlatformData& d = arraysOf(data);
    const double dt = getStepSize();
    const int n = (int) inverseMass.size();
    const int groups = getIntegrationForceGroups();
    const double kick = synchronous ? 0.5 * dt : dt;  // velocity Verlet kicks twice a step
    // Velocity Verlet's closing kick of a step and the next step's opening kick and drift
    // go in one loop (one pass over the grains, one call on the threads: the same
    // operations on each grain in the same order) where nothing comes between them: no
    // sampler, and the HertzForce the System's only force (memo), whose state update
    // changes nothing.  pending: the closing kick of the last step is still to make.
    const bool fuse = synchronous && damper == nullptr && samplers.empty() && memo != nullptr;
    bool pending = false;
    Workers* pool = stepThreads != nullptr ? stepThreads->workers(n) : nullptr;
    Vec3* const x = d.positions->data();
    Vec3* const v = d.velocities->data();
    const Vec3* const f = d.forces->data();
    const double* const im = inverseMass.data();
    for (int s = 0; s < steps; s++) {
        const bool changed = context->updateContextState();
        // f(t): velocity Verlet keeps the last step's; either may reuse a State's at s = 0;
        // with a damping, f_d(t) too, evaluated with f(t) where it is not held
        if (s == 0 || changed || !synchronous) {
            if (damper != nullptr && !dampingHeld(changed))
                dampedForces(*d.velocities, groups);
            else
                updateForces(s == 0 && !changed, groups);
        }
        if (!samplers.empty() && !synchronous)
            sampleIfDue();  // the leapfrog's instant t, now that f(t) is at hand
        if (damper != nullptr)
            dampedStep(dt, groups);
        else {
            // each grain on its own: in shares on the force's threads (the same numbers);
            // the arrays captured by value (the stores into v and x cannot change them)
            if (pending)  // (f: f(t), unchanged: the state update changes nothing here)
                forShares(pool, n, [=](int first, int last) {
                    for (int i = first; i < last; i++) {
                        v[i] += f[i] * (kick * im[i]);  // the last step's closing kick
                        v[i] += f[i] * (kick * im[i]);
                        x[i] += v[i] * dt;
                    }
                });
            else
                forShares(pool, n, [=](int first, int last) {
                    for (int i = first; i < last; i++) {
                        v[i] += f[i] * (kick * im[i]);
                        x[i] += v[i] * dt;
                    }
                });
            pending = false;
            if (synchronous) {
                updateForces(false, groups);  // f(t + dt), at the positions just made
                if (fuse && s + 1 < steps)
                    pending = true;  // made with the next step's opening kick
                else
                    forShares(pool, n, [=](int first, int last) {
                        for (int i = first; i < last; i++)
                            v[i] += f[i] * (kick * im[i]);
                    });
            }
        }
        d.time += dt;
        d.stepCount++;
        if (!samplers.empty() && synchronous)
            sampleIfDue();  // velocity Verlet's instant t + dt, its forces just evaluated
    }
    if (synchronous && memo != nullptr && steps > 0)
        memo->remember(*context, *d.positions);  // the context's forces are those of x now
    if (damper != nullptr && steps > 0) {  // f_d is that of these positions and velocities
        heldPositions = *d.positions;
        heldVelocities = *d.velocities;
    }
}

bool GranularVerletIntegrator::dampingHeld(bool changed) const {
    // Whether dampingForces are f_d(t): those the last step left, where the positions and
    // velocities are still its own to the bit (not set since, not changed by the context's
    // state update).  Otherwise f_d(t) is evaluated from v(t) itself.
    const ReferencePlatform::PlatformData& d = arraysOf(data);
    static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 holds three doubles");
    const size_t n = inverseMass.size();
    return !changed && heldPositions.size() == n && heldVelocities.size() == n
           && std::memcmp(heldPositions.data(), d.positions->data(), n * sizeof(Vec3)) == 0
           && std::memcmp(heldVelocities.data(), d.velocities->data(), n * sizeof(Vec3)) == 0;
}

void GranularVerletIntegrator::dampedForces(const vector<Vec3>& velocities, int groups) {
    // f(x) and f_d(x, velocities) in one evaluation (one pass over the contact list)
    struct Armed {  // the force computes the damping for this evaluation only
        ContactDamper* damper;
        ~Armed() { damper->dampWith(nullptr, nullptr); }
    } armed{damper};
    damper->dampWith(&velocities, &dampingForces);
    updateForces(false, groups);
    dissipationRate = damper->lastDissipation();
}

void GranularVerletIntegrator::dampedStep(double dt, int groups) {
    // Velocity Verlet with the damping forces f_d (see the header): f and dampingForces
    // hold f(t) and f_d(t), dissipationRate its power, on entry; those of t + dt on return.
    ReferencePlatform::PlatformData& d = arraysOf(data);
    const int n = (int) inverseMass.size();
    const double kick = 0.5 * dt;
    vector<Vec3>& x = *d.positions;
    vector<Vec3>& v = *d.velocities;
    const vector<Vec3>& f = *d.forces;
    const vector<Vec3>& fd = dampingForces;
    Workers* pool = stepThreads != nullptr ? stepThreads->workers(n) : nullptr;
    Vec3* const xs = x.data();
    Vec3* const vs = v.data();
    Vec3* const vp = predicted.data();
    const Vec3* const fs = f.data();
    const Vec3* const fds = fd.data();
    const double* const im = inverseMass.data();
    forShares(pool, n, [=](int first, int last) {  // (by value, as in step())
        for (int i = first; i < last; i++) {
            const Vec3 a = (fs[i] + fds[i]) * (kick * im[i]);
            vs[i] += a;
            xs[i] += vs[i] * dt;
            vp[i] = vs[i] + a;  // v*: v(t) + dt (f + f_d)(t) / m
        }
    });
    const double before = dissipationRate;
    dampedForces(predicted, groups);  // f(t + dt) and f_d(t + dt), from v*
    forShares(pool, n, [=](int first, int last) {
        for (int i = first; i < last; i++)
            vs[i] += (fs[i] + fds[i]) * (kick * im[i]);
    });
    dissipated += 0.5 * dt * (before + dissipationRate);
}

void GranularVerletIntegrator::createCheckpoint(std::ostream& stream) const {
    // the damping's state, so that a run resumed from a checkpoint goes on to the bit (an
    // elastic System's checkpoint holds nothing of the integrator, as before damping)
    if (damper == nullptr)
        return;
    const long long count = (long long) heldPositions.size();
    stream.write((const char*) &dissipated, sizeof(dissipated));
    stream.write((const char*) &dissipationRate, sizeof(dissipationRate));
    stream.write((const char*) &count, sizeof(count));
    if (count == 0)
        return;
    for (const vector<Vec3>* held : {&dampingForces, &heldPositions, &heldVelocities})
        stream.write((const char*) held->data(), count * sizeof(Vec3));
}

void GranularVerletIntegrator::loadCheckpoint(std::istream& stream) {
    if (damper == nullptr)
        return;
    long long count = -1;
    stream.read((char*) &dissipated, sizeof(dissipated));
    stream.read((char*) &dissipationRate, sizeof(dissipationRate));
    stream.read((char*) &count, sizeof(count));
    if (!stream || (count != 0 && count != (long long) inverseMass.size()))
        throw OpenMMException("GranularVerletIntegrator: the checkpoint does not hold this "
                              "System's damping");
    heldPositions.resize(count);
    heldVelocities.resize(count);
    if (count == 0)
        return;
    for (vector<Vec3>* held : {&dampingForces, &heldPositions, &heldVelocities})
        stream.read((char*) held->data(), count * sizeof(Vec3));
    if (!stream)
        throw OpenMMException("GranularVerletIntegrator: the checkpoint ends early");
}

void GranularVerletIntegrator::updateForces(bool reuse, int groups) {
    // The forces at the current positions: those the context still holds (where reuse is
    // allowed and the force says so), else evaluated.
    ReferencePlatform::PlatformData& d = arraysOf(data);
    if (reuse && memo != nullptr && memo->holds(*context, *d.positions, groups))
        return;
    if (memo != nullptr)
        memo->setStepping(true);
    if (memo != nullptr && memo->evaluateInto(*context, groups, *d.positions, *d.forces))
        context->getLastForceGroups() = groups;  // as the context's evaluation records it
    else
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
    if (summer->getDimension() != 2)
        return "the native report reads (readReport, readCurrents, the samplers) are 2D only "
               "(positions, velocities and sums in the plane); a 3D HertzForce's reports are "
               "read through an OpenMM State";
    return "";
}

GrainArrays GranularVerletIntegrator::grains() const {
    const ReferencePlatform::PlatformData& d = arraysOf(data);
    return GrainArrays{*d.positions, *d.velocities, *d.forces, mass, inverseMass,
                       synchronous ? 0.0 : 0.5 * getStepSize()};
}

double GranularVerletIntegrator::sumContacts(bool inStep, ContactSums& contacts) {
    // The contact sums and the potential energy of the current instant: inside a step over
    // the list of the forces just evaluated; outside, over those the context holds at these
    // positions (velocity Verlet's after a step), else over an evaluation of f(t) with the
    // sums, which the force remembers and the next step reuses.
    ReferencePlatform::PlatformData& d = arraysOf(data);
    const int groups = getIntegrationForceGroups();
    if (inStep ? summer->sumListed(*d.positions, contacts)
               : summer->sumHeld(*context, *d.positions, groups, contacts))
        return memo->lastEnergy();  // the energy of the forces listed
    summer->sumContacts(&contacts);
    double potential;
    try {
        potential = context->calcForcesAndEnergy(true, true, groups);
    }
    catch (...) {
        summer->sumContacts(nullptr);
        throw;
    }
    summer->sumContacts(nullptr);
    return potential;
}

void GranularVerletIntegrator::reportValues(const GrainSums& g, bool contactSums,
                                            const ContactSums& contacts, double potential,
                                            double* out) const {
    const ReferencePlatform::PlatformData& d = arraysOf(data);
    Vec3 a, b, c;
    context->getPeriodicBoxVectors(a, b, c);
    const double values[] = {d.time, (double) d.stepCount, a[0], b[1], 0.5 * (g.xx + g.yy),
                             potential, g.maxZ,
                             contactSums ? (double) contacts.contacts : NAN,
                             contactSums ? contacts.maxOverlap : NAN,
                             contacts.stress[0], contacts.stress[1], contacts.stress[2], contacts.stress[3],
                             g.xx, g.xy, g.xy, g.yy, g.px, g.py, g.lowX, g.lowY, g.highX, g.highY,
                             dissipated, dissipationRate};
    static_assert(sizeof(values) == REPORT_VALUES * sizeof(double), "the values of a report read");
    std::copy(values, values + REPORT_VALUES, out);
}

void GranularVerletIntegrator::readReport(bool sums, double* positionsOut, double* velocitiesOut,
                                          double* forcesOut, double* energy, double* out) {
    const std::string why = reportUnavailable();
    if (!why.empty())
        throw OpenMMException("GranularVerletIntegrator: " + why);
    double potential = NAN;
    ContactSums contacts;
    bool forcesHere = true;
    contacts.particleEnergy = energy;
    if (sums)
        potential = sumContacts(false, contacts);
    else {  // v(t) of velocity Verlet needs no forces: NaN if none is at hand, as a State's
        forcesHere = forcesAtPositions(!synchronous);
        potential = forcesHere ? memo->lastEnergy() : NAN;  // the energy of those forces
    }
    const GrainSums g = sumGrains(grains(), positionsOut, velocitiesOut, forcesOut,
                                  forcesHere ? 1.0 : NAN);
    reportValues(g, sums, contacts, potential, out);
}

bool GranularVerletIntegrator::forcesAtPositions(bool evaluate) {
    // f(t) at the current positions: those the context holds, or (if evaluate) evaluated
    // outside a step, so that the force remembers them and the next step reuses them.
    ReferencePlatform::PlatformData& d = arraysOf(data);
    const int groups = getIntegrationForceGroups();
    if (memo->holds(*context, *d.positions, groups))
        return true;
    if (!evaluate)
        return false;
    context->calcForcesAndEnergy(true, false, groups);
    return true;
}

namespace {

/* The SIMD lanes of readCurrents: a vector register of doubles (the GCC/Clang vector
 * extension; where the CPU lacks such registers, the compiler splits it). */
#if defined(__AVX512F__)
constexpr int LANES = 8;
#else
constexpr int LANES = 4;
#endif
typedef double Lanes __attribute__((vector_size(LANES * sizeof(double))));
constexpr int CHUNK = 2 * LANES;  // grains a time: two registers' worth, for two chains

/* The integer nearest to y (|y| < 2^51; ties to even), by the 1.5 x 2^52 shift, which
 * vectorises where std::floor does not (GCC keeps floor scalar under trapping math). */
inline double nearest(const double y) {
    const double shift = 6755399441055744.0;
    return (y + shift) - shift;
}

/* cos and sin of 2 pi u (u in turns): the nearest quarter turn q/4 taken out exactly, the
 * rest, |2 pi (u - q/4)| <= pi/4, by its Taylor series (to t^15 and t^16: truncation below
 * 1e-16), turned by q quarter turns: within 2e-16 of cos and sin of 2 pi u.  No table and
 * no branch, so that the loop over the grains vectorises; the same steps as the numba
 * path's (engine/observables.py, _phases). */
inline void phase(const double u, double& c, double& s) {
    const double q = nearest(4.0 * u);
    const double t = 2.0 * M_PI * (u - 0.25 * q);
    const double t2 = t * t;
    const double sp = t * (1.0 + t2 * (-1.0 / 6 + t2 * (1.0 / 120 + t2 * (-1.0 / 5040
                      + t2 * (1.0 / 362880 + t2 * (-1.0 / 39916800 + t2 * (1.0 / 6227020800.0
                      + t2 * (-1.0 / 1307674368000.0))))))));
    const double cp = 1.0 + t2 * (-0.5 + t2 * (1.0 / 24 + t2 * (-1.0 / 720 + t2 * (1.0 / 40320
                      + t2 * (-1.0 / 3628800 + t2 * (1.0 / 479001600.0 + t2 * (-1.0 / 87178291200.0
                      + t2 * (1.0 / 20922789888000.0))))))));
    const double k = q - 4.0 * nearest(0.25 * q);  // q mod 4, as -2, -1, 0, 1 or 2
    const bool odd = k == 1.0 || k == -1.0, half = k == 2.0 || k == -2.0;
    const double a = odd ? sp : cp, b = odd ? cp : sp;
    c = (half || k == 1.0) ? -a : a;   // quarter turns 1 and 2
    s = (half || k == -1.0) ? -b : b;  // quarter turns 2 and 3
}

/* copy LANES doubles (no alignment needed) into a vector register, and back */
inline void load(Lanes& lanes, const double* from) {
    std::memcpy(&lanes, from, sizeof(Lanes));
}

inline void store(double* to, const Lanes& lanes) {
    std::memcpy(to, &lanes, sizeof(Lanes));
}

/* The two loops of the currents, compiled twice where the build is portable on x86-64:
 * for the baseline and for x86-64-v3 (AVX2 with fused multiply-adds), the one this CPU
 * runs chosen when the library loads (GCC/Clang function multiversioning).  A build for
 * this CPU (GRANULAR_NATIVE) or another architecture compiles them once. */
#if defined(__x86_64__) && defined(__ELF__) && !defined(__AVX2__)
#define GRANULAR_LANES_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define GRANULAR_LANES_CLONES
#endif

/* u (turns) in cs -> cs, sn = cos, sin 2 pi u, for n grains in lanes. */
GRANULAR_LANES_CLONES
void phases(double* cs, double* sn, int n) {
#pragma omp simd
    for (int i = 0; i < n; i++)
        phase(cs[i], cs[i], sn[i]);
}

/* The sums of the current densities over padded grains (a multiple of CHUNK) for the
 * rows n = 1 .. nk, lane by lane into sums (4 nk x LANES doubles, zero at first: Re, Im
 * of j_x, then of j_y; no alignment assumed, as a vector<double> has none to spare).  A
 * chunk of 2 x LANES grains at a time: its e^(i n k1 x) stay in registers while n runs,
 * the sums of each row accumulate lane by lane in memory (reassociated, as numba's
 * fastmath does), summed over the lanes by the caller. */
GRANULAR_LANES_CLONES
void currentSums(const double* cs, const double* sn, const double* vx, const double* vy,
                 int padded, int nk, double* sums) {
    for (int first = 0; first < padded; first += CHUNK) {
        Lanes c0, c1, s0, s1, x0, x1, y0, y1;
        load(c0, cs + first), load(c1, cs + first + LANES);
        load(s0, sn + first), load(s1, sn + first + LANES);
        load(x0, vx + first), load(x1, vx + first + LANES);
        load(y0, vy + first), load(y1, vy + first + LANES);
        Lanes re0 = c0, re1 = c1, im0 = s0, im1 = s1;
        double* a = sums;
        for (int row = 0; row < nk; row++, a += 4 * LANES) {
            Lanes a0, a1, a2, a3;
            load(a0, a), load(a1, a + LANES), load(a2, a + 2 * LANES), load(a3, a + 3 * LANES);
            a0 = a0 + x0 * re0;  // one fused multiply-add each (where there are)
            a0 = a0 + x1 * re1;
            a1 = a1 + x0 * im0;
            a1 = a1 + x1 * im1;
            a2 = a2 + y0 * re0;
            a2 = a2 + y1 * re1;
            a3 = a3 + y0 * im0;
            a3 = a3 + y1 * im1;
            store(a, a0), store(a + LANES, a1), store(a + 2 * LANES, a2), store(a + 3 * LANES, a3);
            const Lanes t0 = re0 * c0 - im0 * s0, t1 = re1 * c1 - im1 * s1;
            im0 = re0 * s0 + im0 * c0;
            im1 = re1 * s1 + im1 * c1;
            re0 = t0;
            re1 = t1;
        }
    }
}

} // namespace

void GranularVerletIntegrator::readCurrents(double k1, int nk, double* out) {
    const std::string why = reportUnavailable();
    if (!why.empty())
        throw OpenMMException("GranularVerletIntegrator: " + why);
    if (!(k1 > 0) || !std::isfinite(k1) || nk < 1)
        throw OpenMMException("GranularVerletIntegrator: the currents need k1 > 0 and nk >= 1");
    if (!synchronous)
        forcesAtPositions(true);
    currentsRow(k1, nk, out);
}

/* readCurrents' sums, from the arrays as they are (the leapfrog's forces must be those at
 * the current positions). */
void GranularVerletIntegrator::currentsRow(double k1, int nk, double* out) {
    ReferencePlatform::PlatformData& d = arraysOf(data);
    const vector<Vec3>& x = *d.positions;
    const double turns = k1 / (2.0 * M_PI);  // per sigma
    const int n = (int) inverseMass.size();
    // e^(i k1 x) and v(t) of every grain first (simple loops, vectorised), padded to
    // whole chunks with grains at rest (v = 0), then e^(i n k1 x) by the recurrence over n
    const int padded = (n + CHUNK - 1) / CHUNK * CHUNK;
    for (vector<double>* buffer : {&cosines, &sines, &vx, &vy})
        buffer->resize(padded);
    std::fill(cosines.begin() + n, cosines.end(), 1.0);  // the padding: e^(i 0), at rest
    std::fill(sines.begin() + n, sines.end(), 0.0);
    std::fill(vx.begin() + n, vx.end(), 0.0);
    std::fill(vy.begin() + n, vy.end(), 0.0);
    double* cs = cosines.data();
    double* sn = sines.data();
    for (int i = 0; i < n; i++)
        cs[i] = x[i][0] * turns;  // u, then cos 2 pi u (the phase loop reads contiguous u)
    const GrainArrays g = grains();
    for (int i = 0; i < n; i++) {
        vx[i] = synchronousVelocity(g, i, 0);
        vy[i] = synchronousVelocity(g, i, 1);
    }
    phases(cs, sn, n);
    vector<double> sums((size_t) nk * 4 * LANES, 0.0);
    currentSums(cs, sn, vx.data(), vy.data(), padded, nk, sums.data());
    const double norm = n > 0 ? 1.0 / std::sqrt((double) n) : 0.0;
    for (int row = 0; row < nk; row++)
        for (int component = 0; component < 4; component++) {
            const double* lanes = sums.data() + (size_t) (4 * row + component) * LANES;
            double total = 0;
            for (int l = 0; l < LANES; l++)
                total += lanes[l];
            out[4 * row + component] = total * norm;
        }
    out[4 * nk] = d.time;
    out[4 * nk + 1] = (double) d.stepCount;
}

int GranularVerletIntegrator::sampleCurrents(double k1, int nk, int interval, int capacity) {
    if (!(k1 > 0) || !std::isfinite(k1) || nk < 1)
        throw OpenMMException("GranularVerletIntegrator: sampling the currents needs k1 > 0 "
                              "and nk >= 1");
    Sampler& sampler = addSampler(interval, capacity, 4 * nk + 2);
    sampler.k1 = k1;
    sampler.nk = nk;
    return (int) samplers.size() - 1;
}

int GranularVerletIntegrator::sampleReports(int interval, int capacity, const BinGrid& bins) {
    if (bins.count < 0 || (bins.count > 0 && !(bins.width > 0 && std::isfinite(bins.width)
                                                && std::isfinite(bins.origin))))
        throw OpenMMException("GranularVerletIntegrator: the bins need count >= 0, a finite "
                              "width > 0 and a finite origin");
    Sampler& sampler = addSampler(interval, capacity, REPORT_VALUES + 5 * bins.count);
    sampler.currents = false;
    sampler.bins = bins;
    return (int) samplers.size() - 1;
}

GranularVerletIntegrator::Sampler& GranularVerletIntegrator::addSampler(int interval, int capacity,
                                                                        int width) {
    const std::string why = reportUnavailable();
    if (!why.empty())
        throw OpenMMException("GranularVerletIntegrator: " + why);
    if (interval < 1 || capacity < 1)
        throw OpenMMException("GranularVerletIntegrator: sampling needs interval >= 1 and "
                              "capacity >= 1");
    const ReferencePlatform::PlatformData& d = arraysOf(data);
    samplers.emplace_back();
    Sampler& sampler = samplers.back();
    sampler.interval = interval;
    sampler.capacity = capacity;
    sampler.width = width;
    sampler.through = d.stepCount;  // the current instant is not the sampler's
    sampler.rows.reserve((size_t) capacity * width);
    sampledEnergy.resize(inverseMass.size());
    return sampler;
}

GranularVerletIntegrator::Sampler& GranularVerletIntegrator::samplerOf(int handle) {
    if (handle < 0 || handle >= (int) samplers.size())
        throw OpenMMException("GranularVerletIntegrator: no sampler " + std::to_string(handle));
    return samplers[handle];
}

int GranularVerletIntegrator::getSampleWidth(int handle) const {
    if (handle < 0 || handle >= (int) samplers.size())
        throw OpenMMException("GranularVerletIntegrator: no sampler " + std::to_string(handle));
    return samplers[handle].width;
}

bool GranularVerletIntegrator::sampleDue(const Sampler& sampler) const {
    const ReferencePlatform::PlatformData& d = arraysOf(data);
    return d.stepCount % sampler.interval == 0 && d.stepCount > sampler.through;
}

void GranularVerletIntegrator::sampleRow(Sampler& sampler, bool inStep, bool& summed,
                                         ContactSums& contacts, double& potential, double* out) {
    // One row of a sampler at the current instant; the contact sums once for all samplers
    // of the instant (summed says whether contacts and potential hold them already).
    if (sampler.currents) {
        if (!inStep && !synchronous)
            forcesAtPositions(true);
        currentsRow(sampler.k1, sampler.nk, out);
        return;
    }
    if (!summed) {
        contacts = ContactSums();
        contacts.particleEnergy = sampledEnergy.data();
        potential = sumContacts(inStep, contacts);
        summed = true;
    }
    const GrainArrays g = grains();
    reportValues(sumGrains(g, nullptr, nullptr, nullptr, 1.0), true, contacts, potential, out);
    if (sampler.bins.count > 0) {  // x folded into a periodic box, as the State's path does
        Vec3 a, b, c;
        context->getPeriodicBoxVectors(a, b, c);
        const double period = context->getSystem().usesPeriodicBoundaryConditions() ? a[0] : 0.0;
        binRow(g, sampledEnergy.data(), sampler.bins, period, out + REPORT_VALUES);
    }
}

void GranularVerletIntegrator::sampleIfDue() {
    ReferencePlatform::PlatformData& d = arraysOf(data);
    bool summed = false;
    ContactSums contacts;
    double potential = NAN;
    for (Sampler& sampler : samplers) {
        if (!sampleDue(sampler))
            continue;
        sampler.through = d.stepCount;
        if (sampler.rows.size() >= (size_t) sampler.capacity * sampler.width) {
            sampler.overflow = true;  // nobody took the rows: say so at the next take
            continue;
        }
        sampler.rows.resize(sampler.rows.size() + sampler.width);
        sampleRow(sampler, true, summed, contacts, potential,
                  sampler.rows.data() + sampler.rows.size() - sampler.width);
    }
}

int GranularVerletIntegrator::take(int handle, bool current, double* out, int capacity) {
    const std::string why = reportUnavailable();
    if (!why.empty())
        throw OpenMMException("GranularVerletIntegrator: " + why);
    Sampler& sampler = samplerOf(handle);
    if (sampler.overflow)
        throw OpenMMException("GranularVerletIntegrator: a sampler was full and left rows out "
                              "(nobody took them for too long)");
    ReferencePlatform::PlatformData& d = arraysOf(data);
    const int count = (int) (sampler.rows.size() / sampler.width);
    const bool due = current && sampleDue(sampler);
    if (count + (due ? 1 : 0) > capacity)
        throw OpenMMException("GranularVerletIntegrator: more sampled rows than the room given");
    if (due) {  // first: if the read throws, the rows stay for the next take
        bool summed = false;
        ContactSums contacts;
        double potential = NAN;
        sampleRow(sampler, false, summed, contacts, potential, out + (size_t) count * sampler.width);
        sampler.through = d.stepCount;
    }
    std::copy(sampler.rows.begin(), sampler.rows.end(), out);
    sampler.rows.clear();
    return count + (due ? 1 : 0);
}

double GranularVerletIntegrator::computeKineticEnergy() {
    if (synchronous) {
        ReferencePlatform::PlatformData& d = arraysOf(data);
        double energy = 0;
        for (size_t i = 0; i < inverseMass.size(); i++)
            if (inverseMass[i] != 0)
                energy += (*d.velocities)[i].dot((*d.velocities)[i]) / inverseMass[i];
        return 0.5 * energy;
    }
    // v(t) = v(t - dt/2) + (dt/2) f(t)/m with the forces at the current positions
    ReferencePlatform::PlatformData& d = arraysOf(data);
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

} // namespace GranularPlugin
