#ifndef GRANULAR_CONTACT_PASS_H_
#define GRANULAR_CONTACT_PASS_H_

/* The contact sums of a report over HertzForce's Verlet list (ContactPass.cpp), apart from
 * the force pass: HertzForceImpl.cpp owns the list, this file reads it.  Reduced units: lengths
 * sigma, energies K. */

#include "internal/ContactSums.h"

#include "openmm/Vec3.h"

#include <vector>

namespace GranularPlugin {

/* One entry of the Verlet list of particle i: the partner j > i, the periodic image of
 * the pair (index into the list's table of shifts) and 1/(R_i + R_j). */
struct ListEntry {
    int j;
    int image;
    double invSigma;
};

/* The list as the contact pass reads it: its entries in CSR order (entries[start[i]..
 * start[i+1]) belong to particle i) and the particle i of each, the shifts of the images,
 * the radii. */
struct ListView {
    const std::vector<ListEntry>& entries;
    const std::vector<int>& owner;
    const std::vector<OpenMM::Vec3>& shifts;
    const std::vector<double>& radii;
};

/* Sums ContactSums over the listed pairs in blocks of entries: the separations gathered,
 * then the square roots and divisions of a block in SIMD lanes (no branch on the contact
 * test: every listed pair is computed, the contacts selected), then each pair's energy
 * added to its two grains.  The scratch of the blocks is kept between calls. */
class ContactPass {
public:
    void sum(const ListView& list, const std::vector<OpenMM::Vec3>& positions, double K,
             double alpha, ContactSums& sums);
private:
    std::vector<double> dx, dy, dz, sigma, invSigma, r, strain, derivative, half;
};

} // namespace GranularPlugin

#endif
