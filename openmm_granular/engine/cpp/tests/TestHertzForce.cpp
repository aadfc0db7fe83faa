/* HertzForce on the host (Reference, CPU): the forces are minus the gradient of the
 * energy (central finite differences), they obey Newton's third law, and the Verlet list
 * gives the forces and energy of all pairs after the grains have moved, a little (the list
 * kept) and beyond the skin (rebuilt), open and periodic, on 1 and on 3 threads. */
#include "TestSupport.h"

#include "openmm/State.h"
#include "openmm/VerletIntegrator.h"

#include <memory>

using namespace GranularTest;
using GranularPlugin::HertzForce;
using OpenMM::Context;
using OpenMM::Platform;
using OpenMM::State;

namespace {

struct Setup {
    Packing packing;
    std::unique_ptr<OpenMM::System> system;
    std::unique_ptr<OpenMM::VerletIntegrator> integrator;
    std::unique_ptr<Context> context;
};

void make(Setup& s, int n, bool periodic, double alpha, int threads, const std::string& platform,
          unsigned seed) {
    s.packing = randomPacking(n, 0.95, seed);
    s.system.reset(makeSystem(s.packing, new HertzForce(1.7, alpha, 0.3, threads), periodic));
    s.integrator.reset(new OpenMM::VerletIntegrator(0.001));
    s.context.reset(new Context(*s.system, *s.integrator, Platform::getPlatformByName(platform)));
    s.context->setPositions(s.packing.positions);
}

double energyAt(Context& context, const std::vector<Vec3>& x) {
    context.setPositions(x);
    return context.getState(State::Energy).getPotentialEnergy();
}

void forcesAreMinusTheGradient(bool periodic, double alpha) {
    Setup s;
    make(s, 60, periodic, alpha, 1, "Reference", 11);
    std::vector<Vec3> x = s.packing.positions;
    const State state = s.context->getState(State::Forces | State::Energy);
    GRANULAR_CHECK(state.getPotentialEnergy() > 0, "the packing has no overlaps");
    const double h = 1e-6;
    double largest = 0;
    for (const Vec3& f : state.getForces())
        largest = std::max(largest, std::sqrt(f.dot(f)));
    for (int i = 0; i < 60; i += 7)
        for (int a = 0; a < 2; a++) {
            std::vector<Vec3> plus = x, minus = x;
            plus[i][a] += h;
            minus[i][a] -= h;
            const double gradient = (energyAt(*s.context, plus) - energyAt(*s.context, minus)) / (2 * h);
            checkClose(state.getForces()[i][a], -gradient, 1e-6 * largest,
                       "force " + std::to_string(i) + "." + std::to_string(a) + " vs -dE/dx");
        }
}

void newtonsThirdLaw(bool periodic) {
    Setup s;
    make(s, 300, periodic, 2.5, 1, "Reference", 12);
    const std::vector<Vec3> f = s.context->getState(State::Forces).getForces();
    Vec3 total;
    double scale = 0;
    for (const Vec3& fi : f) {
        total += fi;
        scale += std::sqrt(fi.dot(fi));
    }
    GRANULAR_CHECK(scale > 0, "no forces");
    GRANULAR_CHECK(std::sqrt(total.dot(total)) <= 1e-13 * scale,
                   "the forces sum to " << std::sqrt(total.dot(total)) << " of " << scale);
}

void listGivesAllPairs(bool periodic, int threads, const std::string& platform) {
    Setup s;
    make(s, 400, periodic, 2.5, threads, platform, 13);
    std::mt19937 random(14);
    std::normal_distribution<double> gauss(0.0, 1.0);
    std::vector<Vec3> x = s.packing.positions;
    // first moves well below skin/2 (the list is kept), then beyond the skin (it is rebuilt)
    const double steps[] = {0.02, 0.02, 0.05, 0.05, 0.4, 0.02, 0.8, 0.1};
    for (double size : steps) {
        for (Vec3& xi : x)
            xi += Vec3(size * gauss(random), size * gauss(random), 0.0);
        s.context->setPositions(x);
        const State state = s.context->getState(State::Forces | State::Energy);
        std::vector<Vec3> expected;
        const double energy = allPairs(s.packing, x, 1.7, 2.5, periodic, expected);
        // the CPU platform's State carries the forces in single precision
        const double tolerance = platform == "CPU" ? 1e-6 : 1e-12;
        checkClose(state.getPotentialEnergy(), energy, tolerance, "energy after a move of " + std::to_string(size));
        double largest = 0;
        for (const Vec3& f : expected)
            largest = std::max(largest, std::sqrt(f.dot(f)));
        for (size_t i = 0; i < x.size(); i++)
            for (int a = 0; a < 3; a++)
                checkClose(state.getForces()[i][a], expected[i][a], tolerance * largest,
                           platform + " force of grain " + std::to_string(i) + " after a move of " + std::to_string(size));
    }
}

void badParametersAreRefused() {
    const char* messages[] = {"K must", "alpha must", "skin must", "threads must"};
    for (int k = 0; k < 4; k++) {
        bool refused = false;
        try {
            HertzForce force(k == 0 ? -1.0 : 1.0, k == 1 ? 1.5 : 2.5, k == 2 ? 0.0 : 0.3, k == 3 ? 0 : 1);
        }
        catch (const OpenMM::OpenMMException& error) {
            refused = std::string(error.what()).find(messages[k]) != std::string::npos;
        }
        GRANULAR_CHECK(refused, "HertzForce did not refuse a bad parameter naming it: " << messages[k]);
    }
}

} // namespace

int main() {
    return runTests("TestHertzForce", []() {
        loadOpenMMPlugins();
        for (bool periodic : {false, true}) {
            forcesAreMinusTheGradient(periodic, 2.5);
            forcesAreMinusTheGradient(periodic, 2.0);
            newtonsThirdLaw(periodic);
            listGivesAllPairs(periodic, 1, "Reference");
            listGivesAllPairs(periodic, 3, "Reference");
        }
        bool cpu = false;
        for (int i = 0; i < Platform::getNumPlatforms(); i++)
            cpu = cpu || Platform::getPlatform(i).getName() == "CPU";
        if (cpu)
            listGivesAllPairs(true, 1, "CPU");
        std::printf("TestHertzForce: on Reference%s\n", cpu ? " and CPU" : " (no CPU platform)");
        badParametersAreRefused();
    });
}
