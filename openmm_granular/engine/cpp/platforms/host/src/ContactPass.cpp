/* The contact sums of a report (ContactPass.h).  This file is compiled with
 * -ffp-contract=off (CMakeLists.txt): no fused multiply-add, every product rounded on its
 * own as in the Python path (engine/reports/compiled_sums.py, numba without fastmath), so that the
 * contact criterion r < R_i + R_j, with r = sqrt(dx dx + dy dy + dz dz), is the Python
 * path's exactly and grains that just touch count as the same contacts on both paths.
 * The rest multiplies by 1/(R_i + R_j) and 1/r where Python divides (one division a pair
 * instead of four) and sums in another order: a few ulp apart. */
#include "ContactPass.h"
#include "internal/HertzPair.h"

#include <algorithm>
#include <cmath>

using OpenMM::Vec3;
using std::vector;

namespace GranularPlugin {

namespace {

/* Entries per block: the block's scratch (9 doubles an entry) stays in L1. */
const int BLOCK = 256;

} // namespace

void ContactPass::sum(const ListView& list, const vector<Vec3>& positions, double K, double alpha,
                      ContactSums& sums) {
    const int n = (int) positions.size();
    const int listed = (int) list.entries.size();
    const bool hertz = isHertz(alpha);
    for (vector<double>* v : {&dx, &dy, &dz, &sigma, &invSigma, &r, &strain, &derivative, &half})
        v->resize(BLOCK);
    double* const ex = dx.data();
    double* const ey = dy.data();
    double* const ez = dz.data();
    double* const es = sigma.data();
    double* const eq = invSigma.data();
    double* const er = r.data();
    double* const strains = strain.data();
    double* const powers = derivative.data();
    double* const halves = half.data();
    std::fill(sums.particleEnergy, sums.particleEnergy + n, 0.0);
    double sxx = 0, sxy = 0, syx = 0, syy = 0, overlap = 0;
    long contacts = 0;
    for (int k0 = 0; k0 < listed; k0 += BLOCK) {
        const int m = std::min(BLOCK, listed - k0);
        const ListEntry* const entry = list.entries.data() + k0;
        const int* const owner = list.owner.data() + k0;
        // 1. separations (the minimum image found when the list was built), contact distances
        for (int t = 0; t < m; t++) {
            const int i = owner[t], j = entry[t].j;
            const Vec3 d = positions[j] - positions[i] - list.shifts[entry[t].image];
            ex[t] = d[0];
            ey[t] = d[1];
            ez[t] = d[2];
            es[t] = list.radii[i] + list.radii[j];
            eq[t] = entry[t].invSigma;
        }
        // 2. distances and strains of every pair, in lanes
#pragma omp simd
        for (int t = 0; t < m; t++) {
            const double r2 = ex[t] * ex[t] + ey[t] * ey[t] + ez[t] * ez[t];
            er[t] = std::sqrt(r2);
            strains[t] = std::max(0.0, 1.0 - er[t] * eq[t]);
        }
        // 3. strain^(alpha - 1): in lanes for Hertz's 5/2 (a root), pow otherwise
        if (hertz) {
#pragma omp simd
            for (int t = 0; t < m; t++)
                powers[t] = strainPower(strains[t], alpha, true);
        }
        else
            for (int t = 0; t < m; t++)
                powers[t] = strainPower(strains[t], alpha, false);
        // 4. the contacts (0 < r < R_i + R_j; r = 0 is a grain on itself), selected
#pragma omp simd reduction(+ : sxx, sxy, syx, syy, contacts) reduction(max : overlap)
        for (int t = 0; t < m; t++) {
            const bool touching = (er[t] > 0) & (er[t] < es[t]);
            const double scale = K * forceOverDistance(alpha, eq[t], powers[t], er[t]);  // |f| / r
            const double fx = ex[t] * scale, fy = ey[t] * scale;
            halves[t] = touching ? 0.5 * K * pairEnergy(strains[t], powers[t]) : 0.0;
            sxx += touching ? ex[t] * fx : 0.0;  // selected, not multiplied by 0: a pair
            sxy += touching ? ex[t] * fy : 0.0;  // apart may be inf or NaN here
            syx += touching ? ey[t] * fx : 0.0;
            syy += touching ? ey[t] * fy : 0.0;
            contacts += touching ? 1 : 0;
            overlap = std::max(overlap, touching ? strains[t] : 0.0);
        }
        // 5. each pair's energy, half to each grain
        for (int t = 0; t < m; t++) {
            sums.particleEnergy[owner[t]] += halves[t];
            sums.particleEnergy[entry[t].j] += halves[t];
        }
    }
    sums.stress[0] = sxx;
    sums.stress[1] = sxy;
    sums.stress[2] = syx;
    sums.stress[3] = syy;
    sums.contacts = contacts;
    sums.maxOverlap = overlap;
}

} // namespace GranularPlugin
