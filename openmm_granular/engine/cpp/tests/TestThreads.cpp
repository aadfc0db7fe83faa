/* The pair loop's two forms and its threads (HertzForceImpl): the SIMD lanes and the loop
 * one pair at a time give the same forces to the bit, and both the Hertz law summed over
 * all pairs to round-off, on random, jammed-like and lattice packings and at exactly the
 * contact distance; the whole step on 1, 2 and 3 threads gives the same trajectory to the
 * bit, elastic and damped; velocity Verlet still conserves the energy; the pool's choice
 * between its threads and the caller alone (ThreadsPay) follows its rule.  The forms and the
 * threads are forced through HertzForceImpl's tuning knobs (GRANULAR_PAIR_LOOP,
 * GRANULAR_THREAD_GRAINS = 1: threads even for a few hundred grains).  Reduced units:
 * lengths sigma, energies K, masses m, times tau. */
#include "GranularVerletIntegrator.h"
#include "HertzForce.h"
#include "TestSupport.h"
#include "internal/HertzPair.h"
#include "internal/Workers.h"

#include "openmm/Context.h"
#include "openmm/State.h"

#include <cstdlib>
#include <memory>

using namespace OpenMM;
using namespace GranularPlugin;
using namespace GranularTest;
using std::vector;

namespace {

struct Run {
    std::unique_ptr<System> system;
    std::unique_ptr<GranularVerletIntegrator> integrator;
    std::unique_ptr<Context> context;
};

/* A context of the packing; loop: "lanes", "scalar" or "" (the default choice). */
Run makeRun(const Packing& p, const char* loop, int threads, bool periodic, double K = 1.0,
            double alpha = 2.5, int law = NO_DAMPING, double coefficient = 0, double speed = 0.05) {
    if (*loop)
        setenv("GRANULAR_PAIR_LOOP", loop, 1);
    else
        unsetenv("GRANULAR_PAIR_LOOP");
    setenv("GRANULAR_THREAD_GRAINS", "1", 1);
    HertzForce* force = new HertzForce(K, alpha, 0.3, threads);
    if (law != NO_DAMPING)
        force->setDamping(law, coefficient, true);
    Run run;
    run.system.reset(makeSystem(p, force, periodic));
    run.integrator.reset(new GranularVerletIntegrator(0.002, true));
    run.context.reset(new Context(*run.system, *run.integrator, Platform::getPlatformByName("Reference")));
    unsetenv("GRANULAR_PAIR_LOOP");
    unsetenv("GRANULAR_THREAD_GRAINS");
    run.context->setPositions(p.positions);
    std::mt19937 random(5);
    std::normal_distribution<double> normal(0.0, speed);
    vector<Vec3> v;
    for (size_t i = 0; i < p.positions.size(); i++)
        v.push_back(Vec3(normal(random), normal(random), 0.0));
    run.context->setVelocities(v);
    return run;
}

/* A hexagonal lattice of touching grains, radii 0.5 (their contacts within round-off of
 * the contact distance: some just in contact, some just apart), one grain in a few pushed
 * into its neighbour, in the square of side side (periodic in neither direction). */
Packing lattice(int nx, int ny) {
    Packing p;
    for (int r = 0; r < ny; r++)
        for (int c = 0; c < nx; c++) {
            p.positions.push_back(Vec3(c + 0.5 * (r % 2) + ((c * 7 + r) % 11 == 0 ? 0.01 : 0.0),
                                       r * std::sqrt(3.0) / 2, 0.0));
            p.radii.push_back(0.5);
            p.masses.push_back(1.0);
        }
    p.side = 2.0 * (nx + ny);
    return p;
}

/* Two grains exactly at the contact distance (r = R_i + R_j, exact in binary) and a pair
 * just inside it, far from each other. */
Packing touching() {
    Packing p;
    p.positions = {Vec3(0, 0, 0), Vec3(1.0, 0, 0), Vec3(0, 5, 0), Vec3(0.75, 5, 0),
                   Vec3(10, 0, 0), Vec3(10.999999, 0, 0)};
    p.radii = {0.5, 0.5, 0.25, 0.5, 0.5, 0.5};
    p.masses.assign(6, 1.0);
    p.side = 20;
    return p;
}

void compareForms(const Packing& p, bool periodic, double K, double alpha, double tolerance,
                  const std::string& label) {
    Run lanes = makeRun(p, "lanes", 1, periodic, K, alpha);
    Run scalar = makeRun(p, "scalar", 1, periodic, K, alpha);
    const State a = lanes.context->getState(State::Forces | State::Energy);
    const State b = scalar.context->getState(State::Forces | State::Energy);
    vector<Vec3> expected;
    const double energy = allPairs(p, p.positions, K, alpha, periodic, expected);
    double largest = 0;
    for (const Vec3& f : expected)
        largest = std::max(largest, std::sqrt(f.dot(f)));
    for (size_t i = 0; i < p.positions.size(); i++)
        for (int k = 0; k < 3; k++) {
            const double x = a.getForces()[i][k], y = b.getForces()[i][k];
            GRANULAR_CHECK(x == y, label << ": the lanes' force differs from the scalar loop's at grain "
                                   << i << " (" << x << " vs " << y << ")");
            GRANULAR_CHECK(std::isfinite(x), label << ": a force is not finite at grain " << i);
            checkClose(x / std::max(largest, 1e-300), expected[i][k] / std::max(largest, 1e-300),
                       tolerance, label + ": the force against the all-pairs sum");
        }
    checkClose(a.getPotentialEnergy(), energy, tolerance, label + ": the lanes' energy");
    checkClose(b.getPotentialEnergy(), energy, tolerance, label + ": the scalar loop's energy");
}

void formsAgree() {
    compareForms(randomPacking(700, 0.95, 1), false, 1.0, 2.5, 1e-13, "random, open");
    compareForms(randomPacking(700, 0.95, 2), true, 1.0, 2.5, 1e-13, "random, periodic");
    compareForms(randomPacking(500, 1.2, 3), true, 3.0, 2.5, 1e-13, "jammed-like, K = 3");
    compareForms(randomPacking(400, 0.95, 4), true, 1.0, 2.0, 1e-13, "random, alpha = 2");
    compareForms(lattice(40, 20), false, 1.0, 2.5, 1e-13, "lattice");
}

void exactContact() {
    const Packing p = touching();
    Run lanes = makeRun(p, "lanes", 1, false);
    const State s = lanes.context->getState(State::Forces | State::Energy);
    for (int i = 0; i < 4; i++)
        for (int k = 0; k < 3; k++)
            GRANULAR_CHECK(s.getForces()[i][k] == 0, "a pair at exactly R_i + R_j has no force (grain " << i << ")");
    GRANULAR_CHECK(s.getForces()[5][0] > 0 && s.getForces()[4][0] == -s.getForces()[5][0],
                   "a pair just inside the contact distance pushes apart");
    vector<Vec3> expected;
    const double energy = allPairs(p, p.positions, 1.0, 2.5, false, expected);
    checkClose(s.getPotentialEnergy(), energy, 1e-12, "the energy of the pair just inside");
    checkClose(s.getForces()[5][0], expected[5][0], 1e-12, "the force of the pair just inside");
    compareForms(p, false, 1.0, 2.5, 1e-12, "at the contact distance");
}

/* The positions and velocities after steps, bit for bit, on threads and in a form
 * (speed: the velocities' spread; at 0.5 sigma/tau the grains move by more than skin/2
 * several times, and the list is built anew in the middle of the run). */
void sameTrajectory(const Packing& p, int law, double coefficient, const std::string& label,
                    double speed = 0.05) {
    vector<State> states;
    for (const char* loop : {"scalar", "lanes"})
        for (int threads : {1, 2, 3}) {
            Run run = makeRun(p, loop, threads, true, 1.0, 2.5, law, coefficient, speed);
            run.integrator->step(300);
            states.push_back(run.context->getState(State::Positions | State::Velocities | State::Energy));
        }
    for (size_t r = 1; r < states.size(); r++) {
        for (size_t i = 0; i < p.positions.size(); i++)
            for (int k = 0; k < 3; k++) {
                GRANULAR_CHECK(states[r].getPositions()[i][k] == states[0].getPositions()[i][k],
                               label << ": x differs in run " << r << " at grain " << i);
                GRANULAR_CHECK(states[r].getVelocities()[i][k] == states[0].getVelocities()[i][k],
                               label << ": v differs in run " << r << " at grain " << i);
            }
        GRANULAR_CHECK(states[r].getPotentialEnergy() == states[0].getPotentialEnergy() || r >= 3,
                       label << ": the energy differs on threads (run " << r << ")");
    }
}

void threadsGiveTheSameTrajectory() {
    sameTrajectory(randomPacking(900, 0.92, 7), NO_DAMPING, 0, "elastic");
    sameTrajectory(randomPacking(900, 0.92, 10), NO_DAMPING, 0, "elastic, rebuilt", 0.5);
    sameTrajectory(randomPacking(900, 0.92, 11), VISCOELASTIC, 0.05, "viscoelastic, rebuilt", 0.5);
    sameTrajectory(randomPacking(900, 0.92, 8), VISCOELASTIC, 0.05, "viscoelastic");
    sameTrajectory(randomPacking(900, 0.92, 9), DASHPOT, 0.5, "dashpot");
}

void energyConserved() {
    const Packing p = randomPacking(800, 0.92, 12);
    for (int threads : {1, 2}) {
        Run run = makeRun(p, "", threads, true);
        const State first = run.context->getState(State::Energy);
        run.integrator->step(2000);
        const State last = run.context->getState(State::Energy);
        const double e0 = first.getKineticEnergy() + first.getPotentialEnergy();
        const double e1 = last.getKineticEnergy() + last.getPotentialEnergy();
        GRANULAR_CHECK(std::fabs(e1 - e0) < 1e-4 * e0, "the energy drifts on " << threads << " threads: "
                                                        << e0 << " -> " << e1);
    }
}

/* The pool's choice between its threads and the caller alone (internal/Workers.h), from
 * made-up call times: the logic only (the times themselves are never asserted). */
void threadsPayPolicy() {
    ThreadsPay pays;
    GRANULAR_CHECK(pays.threaded(), "the threads are tried first");
    for (int k = 0; k < ThreadsPay::WINDOW; k++)
        pays.threadedCall(1.0, 1.9);  // they win
    GRANULAR_CHECK(pays.threaded(), "the threads stay where they win");
    long expected = ThreadsPay::FIRST;
    for (int round = 0; round < 3; round++, expected *= 2) {
        for (int k = 0; k < ThreadsPay::WINDOW; k++)
            pays.threadedCall(2.0, 1.0);  // they lose (a helper held back by another job)
        for (long k = 0; k < expected; k++) {
            GRANULAR_CHECK(!pays.threaded(), "call " << k << " of " << expected << " runs on the caller alone");
            pays.aloneCall();
        }
        GRANULAR_CHECK(pays.threaded(), "the threads are tried again after " << expected << " calls");
    }
    for (int k = 0; k < ThreadsPay::WINDOW; k++)
        pays.threadedCall(1.0, 1.9);  // they win again: the next loss waits FIRST calls only
    for (int k = 0; k < ThreadsPay::WINDOW; k++)
        pays.threadedCall(2.0, 1.0);
    for (long k = 0; k < ThreadsPay::FIRST; k++)
        pays.aloneCall();
    GRANULAR_CHECK(pays.threaded(), "after a win the wait is FIRST calls again");
    ThreadsPay partial;
    for (int k = 0; k < ThreadsPay::WINDOW - 1; k++)
        partial.threadedCall(2.0, 1.0);
    GRANULAR_CHECK(partial.threaded(), "no choice before a whole window");
}

} // namespace

int main() {
    return runTests("TestThreads", []() {
        formsAgree();
        exactContact();
        threadsGiveTheSameTrajectory();
        energyConserved();
        threadsPayPolicy();
    });
}
