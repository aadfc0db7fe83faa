/* CommonCalcGranularHertzForceKernel: see CommonHertzKernel.h. */
#include "CommonHertzKernel.h"
#include "internal/HertzPair.h"

#include "openmm/OpenMMException.h"
#include "openmm/common/ComputeForceInfo.h"
#include "openmm/common/ContextSelector.h"
#include "openmm/common/NonbondedUtilities.h"

#include <algorithm>
#include <sstream>
#include <vector>

using namespace OpenMM;
using std::vector;

namespace GranularPlugin {

namespace {

/* OpenMM reorders atoms on the device for locality, but only swaps particles this says
 * are identical (the radius array is indexed by the device's order). */
class HertzForceInfo : public ComputeForceInfo {
public:
    explicit HertzForceInfo(const HertzForce& force) : force(force) {}
    bool areParticlesIdentical(int particle1, int particle2) override {
        return force.getParticleRadius(particle1) == force.getParticleRadius(particle2);
    }
private:
    const HertzForce& force;
};

} // namespace

void CommonCalcGranularHertzForceKernel::initialize(const System& system, const HertzForce& force) {
    ContextSelector selector(cc);
    const int n = force.getNumParticles();
    if (n != system.getNumParticles())
        throw OpenMMException("HertzForce: the number of particles differs from the System's");
    vector<double> values(cc.getPaddedNumAtoms(), 0.5);
    double maxRadius = 0;
    for (int i = 0; i < n; i++) {
        values[i] = force.getParticleRadius(i);
        maxRadius = std::max(maxRadius, values[i]);
    }
    if (cc.getUseDoublePrecision())
        radii.initialize<double>(cc, values.size(), "granularHertzRadii");
    else
        radii.initialize<float>(cc, values.size(), "granularHertzRadii");
    radii.upload(values, true);
    cutoff = 2 * maxRadius;
    periodic = force.usesPeriodicBoundaryConditions();

    // Each pair (i, j) with r < R_i + R_j: V = K s^alpha, s = 1 - r/(R_i + R_j).  The
    // nonbonded kernel adds delta*dEdR to atom 1's force (delta = r_2 - r_1) and wants
    // dEdR = -V'(r)/r; on diagonal tiles it visits each pair twice and halves tempEnergy.
    std::stringstream source;
    source << "if (!isExcluded && r2 < CUTOFF_SQUARED) {\n"
              "    const real granularSigma = granularHertzRadius1 + granularHertzRadius2;\n"
              "    if (r < granularSigma) {\n"
              "        const real granularS = 1 - r/granularSigma;\n"
           << pairSource(force.getK(), force.getAlpha(),
                         [this](double x) { return cc.doubleToString(x); })
           << "    }\n"
              "}\n";
    // Every particle excludes itself (as CustomNonbondedForce does), nothing else.
    vector<vector<int> > exclusions(n);
    for (int i = 0; i < n; i++)
        exclusions[i].push_back(i);
    NonbondedUtilities& nb = cc.getNonbondedUtilities();
    nb.addInteraction(true, periodic, true, cutoff, exclusions, source.str(), force.getForceGroup(), n > 2000);
    nb.addParameter(ComputeParameterInfo(radii, "granularHertzRadius", "real", 1));
    cc.addForce(new HertzForceInfo(force));
}

double CommonCalcGranularHertzForceKernel::execute(ContextImpl& context, bool includeForces, bool includeEnergy) {
    if (periodic) {
        Vec3 a, b, c;
        cc.getPeriodicBoxVectors(a, b, c);
        if (cutoff > 0.5 * a[0] || cutoff > 0.5 * b[1] || cutoff > 0.5 * c[2])
            throw OpenMMException("HertzForce: the contact distance exceeds half the periodic box");
    }
    return 0.0;
}

} // namespace GranularPlugin
