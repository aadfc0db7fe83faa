#ifndef GRANULAR_REPORT_ROWS_H_
#define GRANULAR_REPORT_ROWS_H_

/* The per-grain arithmetic of the reports that GranularVerletIntegrator reads from the
 * platform's arrays (ReportRows.cpp): synchronous velocities, the grains' sums of a thermo
 * row and the bins of a velocity profile.  A read between steps (readReport) and a row
 * taken inside a step (the samplers) call the same functions, compiled once without fused
 * multiply-adds, so that they round alike to the bit, and as the numba path of the same
 * numbers does (engine/reports/compiled_sums.py).  Reduced units: lengths sigma, masses m, times tau. */

#include "openmm/Vec3.h"

#include <vector>

namespace GranularPlugin {

/* What a report reads of the grains: positions, stored velocities, forces f(t) at the
 * positions, masses; lag is dt/2 for the leapfrog's stored v(t - dt/2), 0 for velocity
 * Verlet's v(t). */
struct GrainArrays {
    const std::vector<OpenMM::Vec3>& x;
    const std::vector<OpenMM::Vec3>& v;
    const std::vector<OpenMM::Vec3>& f;
    const std::vector<double>& mass;
    const std::vector<double>& inverseMass;
    double lag;
};

/* v(t) = v + lag f / m of grain i along one axis: the reads' one rule. */
double synchronousVelocity(const GrainArrays& grains, int i, int axis);

/* The grains' sums of a report: sum m v_a v_b (xx, xy, yy), momentum, the positions'
 * bounds (NaN left out) and the largest |z| or |v_z|. */
struct GrainSums {
    double xx = 0, xy = 0, yy = 0, px = 0, py = 0, maxZ = 0;
    double lowX, lowY, highX, highY;
};

/* The sums over the grains, with v(t); where positions is not null, also the planar
 * positions, v(t) and the forces times missing (1, or NaN where none is at hand) into
 * positions, velocities and forces (n x 2 each). */
GrainSums sumGrains(const GrainArrays& grains, double* positions, double* velocities,
                    double* forces, double missing);

/* Bins along x: count of them from origin, width wide. */
struct BinGrid {
    int count = 0;
    double origin = 0, width = 1;
};

/* The profile of compiled_sums.bin_profile into out (5 count doubles): grains per bin, mean v_x
 * and v_y (NaN in empty bins), kinetic and potential energy per bin (energy: n, per grain);
 * period > 0 folds x into [0, period) first (a periodic box's length along x). */
void binRow(const GrainArrays& grains, const double* energy, const BinGrid& grid,
            double period, double* out);

} // namespace GranularPlugin

#endif
