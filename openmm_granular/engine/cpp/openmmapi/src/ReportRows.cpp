/* The per-grain arithmetic of the reports (ReportRows.h).  Compiled with
 * -ffp-contract=off (CMakeLists.txt): every product is rounded on its own, as numba
 * without fastmath rounds it (engine/reports/compiled_sums.py), and as every caller of these functions
 * gets it, whichever way the compiler would have fused their code. */
#include "ReportRows.h"

#include <algorithm>
#include <cmath>

using OpenMM::Vec3;

namespace GranularPlugin {

double synchronousVelocity(const GrainArrays& g, int i, int axis) {
    return g.v[i][axis] + g.lag * g.f[i][axis] * g.inverseMass[i];
}

namespace {

/* sumGrains' pass, with or without the copies: in two independent sets of sums by grain
 * parity, in registers (one chain of dependent additions would cost more than the rest). */
template <bool COPY>
GrainSums sumsOf(const GrainArrays& g, double* positions, double* velocities, double* forces,
                 double missing) {
    GrainSums even, odd;
    for (GrainSums* s : {&even, &odd}) {
        s->lowX = s->lowY = INFINITY;
        s->highX = s->highY = -INFINITY;
    }
    auto one = [&](int i, GrainSums& s) {
        const double ux = synchronousVelocity(g, i, 0), uy = synchronousVelocity(g, i, 1);
        const Vec3& x = g.x[i];
        if (COPY) {
            positions[2 * i] = x[0];
            positions[2 * i + 1] = x[1];
            velocities[2 * i] = ux;
            velocities[2 * i + 1] = uy;
            forces[2 * i] = g.f[i][0] * missing;
            forces[2 * i + 1] = g.f[i][1] * missing;
        }
        const double m = g.mass[i];
        s.xx += m * ux * ux;
        s.yy += m * uy * uy;
        s.xy += m * ux * uy;
        s.px += m * ux;
        s.py += m * uy;
        s.maxZ = std::max(s.maxZ, std::max(std::fabs(x[2]), std::fabs(g.v[i][2])));
        s.lowX = std::min(s.lowX, x[0]);  // std::min(a, NaN) is a: NaN is left out
        s.lowY = std::min(s.lowY, x[1]);
        s.highX = std::max(s.highX, x[0]);
        s.highY = std::max(s.highY, x[1]);
    };
    const int n = (int) g.mass.size();
    int i = 0;
    for (; i + 1 < n; i += 2) {
        one(i, even);
        one(i + 1, odd);
    }
    if (i < n)
        one(i, even);
    GrainSums total;
    total.xx = even.xx + odd.xx;
    total.xy = even.xy + odd.xy;
    total.yy = even.yy + odd.yy;
    total.px = even.px + odd.px;
    total.py = even.py + odd.py;
    total.maxZ = std::max(even.maxZ, odd.maxZ);
    total.lowX = std::min(even.lowX, odd.lowX);
    total.lowY = std::min(even.lowY, odd.lowY);
    total.highX = std::max(even.highX, odd.highX);
    total.highY = std::max(even.highY, odd.highY);
    return total;
}

} // namespace

GrainSums sumGrains(const GrainArrays& grains, double* positions, double* velocities,
                    double* forces, double missing) {
    return positions != nullptr ? sumsOf<true>(grains, positions, velocities, forces, missing)
                                : sumsOf<false>(grains, nullptr, nullptr, nullptr, missing);
}

void binRow(const GrainArrays& g, const double* energy, const BinGrid& grid, double period,
            double* out) {
    // compiled_sums._bin_profile's arithmetic, grain by grain in the same order: the same sums
    const int bins = grid.count;
    double* const count = out;
    double* const vx = out + bins;
    double* const vy = out + 2 * bins;
    double* const kinetic = out + 3 * bins;
    double* const potential = out + 4 * bins;
    std::fill(out, out + 5 * bins, 0.0);
    const int n = (int) g.mass.size();
    for (int i = 0; i < n; i++) {
        double x = g.x[i][0];
        if (period > 0)
            x = x - std::floor(x / period) * period;
        const double where = std::floor((x - grid.origin) / grid.width);
        if (!(where >= 0 && where < bins))  // NaN positions fall out too
            continue;
        const int k = (int) where;
        const double ux = synchronousVelocity(g, i, 0), uy = synchronousVelocity(g, i, 1);
        count[k] += 1;
        vx[k] += ux;
        vy[k] += uy;
        kinetic[k] += 0.5 * g.mass[i] * (ux * ux + uy * uy);
        potential[k] += energy[i];
    }
    for (int k = 0; k < bins; k++) {  // NaN in empty bins, as numpy's 0/0
        vx[k] = count[k] > 0 ? vx[k] / count[k] : NAN;
        vy[k] = count[k] > 0 ? vy[k] / count[k] : NAN;
    }
}

} // namespace GranularPlugin
