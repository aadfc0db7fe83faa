/* HertzForceImpl: the Verlet list, the pair loop and its helper threads.  See
 * HertzForceImpl.h. */
#include "HertzForceImpl.h"
#include "GranularVerletIntegrator.h"
#include "HertzKernels.h"
#include "internal/HertzPair.h"
#include "internal/Workers.h"

#include "openmm/OpenMMException.h"
#include "openmm/internal/ContextImpl.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <condition_variable>
#include <cstring>
#include <functional>
#include <memory>
#include <mutex>
#include <numeric>
#include <thread>

using namespace OpenMM;
using std::vector;

namespace GranularPlugin {

namespace {

/* The functions of the pair loop and the list's candidates, compiled twice where the build
 * is portable on x86-64: for the baseline and for x86-64-v3 (AVX2, and SSE4.1's one-
 * instruction floor), the one this CPU runs chosen when the library loads, as
 * GranularVerletIntegrator.cpp's currents.  Without contraction both give the same bits. */
#if defined(__x86_64__) && defined(__ELF__) && !defined(__AVX2__)
#define GRANULAR_PAIR_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define GRANULAR_PAIR_CLONES
#endif

/* What a share of the list's build reads: the particles, their order by cell, the box. */
struct CandidateGrid {
    const Vec3* positions;
    const double* radii;
    const int* order;
    double skin;
    bool periodic, space;
    Vec3 a, b, c;           // the periodic box's vectors
    double ia, ib, ic;      // 1 / a_x, 1 / b_y, 1 / c_z
};

/* The candidates of the particles at first .. last - 1 in order (one cell): for each, those
 * after it in order in ranges [lows[r], highs[r]) of order, within reach R_i + R_j + skin
 * through the minimum image.  Each written at out + 5 kept as (i, j, n_a, n_b, n_c), i < j,
 * and kept advanced where it is within reach (no branch on the test); returns kept. */
GRANULAR_PAIR_CLONES
size_t cellCandidates(const CandidateGrid& g, int first, int last, const int* lows, const int* highs,
                      int rows, int* out, size_t kept) {
    for (int u = first; u < last; u++) {
        const int i = g.order[u];
        const double ri = g.radii[i];
        for (int r = 0; r < rows; r++)
            for (int w = std::max(lows[r], u + 1); w < highs[r]; w++) {
                const int j = g.order[w];
                const int lo = std::min(i, j), hi = std::max(i, j);
                Vec3 d = g.positions[hi] - g.positions[lo];  // from the lower index
                int nc = 0, nb = 0, na = 0;
                if (g.periodic) {  // minimum image (positions are not wrapped)
                    if (g.space) {  // (in 2D, d and the box's third vector lie along z: nc = 0)
                        nc = (int) std::floor(d[2] * g.ic + 0.5);
                        d -= g.c * nc;
                    }
                    nb = (int) std::floor(d[1] * g.ib + 0.5);
                    d -= g.b * nb;
                    na = (int) std::floor(d[0] * g.ia + 0.5);
                    d -= g.a * na;
                }
                const double reach = ri + g.radii[j] + g.skin;
                int* const slot = out + 5 * kept;
                slot[0] = lo;
                slot[1] = hi;
                slot[2] = na;
                slot[3] = nb;
                slot[4] = nc;
                kept += d.dot(d) < reach * reach;
            }
    }
    return kept;
}

/* Grains per chunk of the pair loop: the chunk's gathered separations and forces (13
 * doubles an entry) stay in L1; the energy is summed by chunks, so that its sum does not
 * depend on the threads.  Entries per block of the crossing pairs (pass 1). */
const int CHUNK = 64;

/* The images (n_a, n_b, n_c) of the list's pairs with every |n| <= IMAGE_REACH (the
 * positions are not wrapped: a grain that has crossed the box a few times) have shifts at
 * the index nearImage gives, the others after them (HertzForceImpl::image). */
const int IMAGE_REACH = 8;
const int IMAGE_WIDTH = 2 * IMAGE_REACH + 1;
const int NEAR_IMAGES = IMAGE_WIDTH * IMAGE_WIDTH * IMAGE_WIDTH;

/* The index of a near image's shift, or -1 for one beyond IMAGE_REACH. */
inline int nearImage(int na, int nb, int nc) {
    if (std::abs(na) > IMAGE_REACH || std::abs(nb) > IMAGE_REACH || std::abs(nc) > IMAGE_REACH)
        return -1;
    return (na + IMAGE_REACH) + IMAGE_WIDTH * ((nb + IMAGE_REACH) + IMAGE_WIDTH * (nc + IMAGE_REACH));
}
const int BLOCK = 256;

/* The fewest grains per thread for which threads are used: below, the step runs on one
 * (the helpers' wake-ups and the passes' barriers cost more than they save).  Measured on
 * 2 idle cores of an AMD EPYC (bench_threads.py's lattice, U_p = 0.01), the step on two
 * threads against one: 125 grains a thread 0.85 x as fast, 250 1.02 x, 500 1.28 x, 1000
 * 1.58 x, 2000 1.65 x. */
const int MINIMUM_GRAINS = 1000;

/* The share of the listed pairs in contact above which the pair loop runs in SIMD lanes
 * (every listed pair computed, the contacts selected): below, one pair at a time with
 * those apart skipped costs less (where few pairs touch, the lanes' square roots and
 * divisions go mostly to pairs apart).  Measured on an AMD EPYC (AVX2), N = 16000, one
 * thread: a lattice where 42 % of the listed pairs touch (within round-off) 404 us a step
 * one at a time, 519 in lanes; squeezed by 2 % (all touch) 607 and 520: the two cross
 * near 0.75. */
const double LANES_SHARE = 0.75;

/* The loop one pair at a time counts the contacts (for that choice) at one evaluation in
 * COUNT_EVERY: the count costs a few per cent of a loop that mispredicts its branch often. */
const long COUNT_EVERY = 32;

} // namespace

HertzForceImpl::HertzForceImpl(const HertzForce& owner) : CustomCPPForceImpl(owner), owner(owner) {
    int n = owner.getNumParticles();
    radii.resize(n);
    for (int i = 0; i < n; i++)
        radii[i] = owner.getParticleRadius(i);
    maxRadius = n > 0 ? *std::max_element(radii.begin(), radii.end()) : 0.0;
    K = owner.getK();
    alpha = owner.getAlpha();
    skin = owner.getSkin();
    threads = owner.getThreads();
    dimension = owner.getDimension();
    periodic = owner.usesPeriodicBoundaryConditions();
    dampingLaw = (DampingLaw) owner.getDampingLaw();
    dampingCoefficient = owner.getDampingCoefficient();
    dampingClipped = owner.getDampingClipped();
    // Tuning knobs, for the tests and benchmarks (the results do not depend on them):
    // GRANULAR_PAIR_LOOP = lanes | scalar fixes the pair loop's form (default: by the
    // share of pairs in contact, LANES_SHARE); GRANULAR_THREAD_GRAINS the fewest grains per
    // thread for threads to be used (default MINIMUM_GRAINS).
    if (const char* loop = std::getenv("GRANULAR_PAIR_LOOP")) {
        if (std::strcmp(loop, "lanes") == 0)
            loopForm = 1;
        else if (std::strcmp(loop, "scalar") == 0)
            loopForm = 2;
    }
    inLanes = loopForm != 2;
    threadGrains = MINIMUM_GRAINS;
    if (const char* grains = std::getenv("GRANULAR_THREAD_GRAINS"))
        threadGrains = std::max(1, std::atoi(grains));
}

HertzForceImpl::~HertzForceImpl() = default;

void HertzForceImpl::initialize(ContextImpl& context) {
    if (owner.getNumParticles() != context.getSystem().getNumParticles())
        throw OpenMMException("HertzForce: the number of particles differs from the System's");
    const Platform& platform = context.getPlatform();
    if (damps()) {  // the damping is the integrator's to add: refuse where none would
        const GranularVerletIntegrator* verlet =
            dynamic_cast<const GranularVerletIntegrator*>(&context.getIntegrator());
        if (verlet == nullptr || !verlet->isSynchronous()
                || (platform.getName() != "Reference" && platform.getName() != "CPU"))
            throw OpenMMException("HertzForce: a damped contact (a velocity-dependent force) runs "
                                  "only with the plugin's velocity Verlet (GranularVerletIntegrator, "
                                  "synchronous) on the Reference or CPU platform (got " +
                                  std::string(verlet == nullptr ? "another integrator"
                                              : verlet->isSynchronous() ? "its velocity Verlet"
                                              : "its leapfrog") + " on " + platform.getName() + ")");
    }
    const std::string name = CalcGranularHertzForceKernel::Name();
    if (owner.usesDeviceKernel() && platform.getName() != "Reference" && platform.getName() != "CPU"
            && platform.supportsKernels({name})) {
        device = platform.createKernel(name, context);
        device.getAs<CalcGranularHertzForceKernel>().initialize(context.getSystem(), owner);
        onDevice = true;
        deviceKernels++;
        return;
    }
    CustomCPPForceImpl::initialize(context);
}

double HertzForceImpl::calcForcesAndEnergy(ContextImpl& context, bool includeForces, bool includeEnergy, int groups) {
    if (!onDevice) {
        memoValid = false;  // whatever happens now, the earlier forces are gone
        const bool ours = (groups & (1 << owner.getForceGroup())) != 0;
        remembering = memoEnabled && !stepping && includeForces && ours;
        const double energy = CustomCPPForceImpl::calcForcesAndEnergy(context, includeForces, includeEnergy, groups);
        memoValid = remembering;
        remembering = false;
        return energy;
    }
    if ((groups & (1 << owner.getForceGroup())) == 0)
        return 0.0;
    return device.getAs<CalcGranularHertzForceKernel>().execute(context, includeForces, includeEnergy);
}

std::atomic<int> HertzForceImpl::deviceKernels{0};

void HertzForceImpl::readBox(ContextImpl& context) {
    if (!periodic)
        return;
    context.getPeriodicBoxVectors(boxA, boxB, boxC);
    if (dimension == 2 && (boxC[0] != 0 || boxC[1] != 0))  // 3D: any reduced box
        throw OpenMMException("HertzForce: the third box vector of a 2D force must lie along z");
    invA = 1.0 / boxA[0];
    invB = 1.0 / boxB[1];
    invC = 1.0 / boxC[2];
    double cutoff = 2 * maxRadius;
    if (cutoff > 0.5 * boxA[0] || cutoff > 0.5 * boxB[1] || cutoff > 0.5 * boxC[2])
        throw OpenMMException("HertzForce: the contact distance exceeds half the periodic box");
}

bool HertzForceImpl::listStale(const vector<Vec3>& positions) const {
    // whether the list must be built before the pair loop: never built, another number of
    // grains, another box; a grain moved by more than skin/2 the pair loop finds itself
    // (moved), and the evaluation is then made again on a list built anew
    if (!built || positions.size() != builtPositions.size())
        return true;
    return periodic && (boxA != builtA || boxB != builtB || boxC != builtC);
}

int HertzForceImpl::image(int na, int nb, int nc) {
    // an image beyond IMAGE_REACH boxes: after the near ones, found by a search
    for (size_t k = NEAR_IMAGES; k < shifts.size(); k++)
        if (shiftKeys[3 * k] == na && shiftKeys[3 * k + 1] == nb && shiftKeys[3 * k + 2] == nc)
            return (int) k;
    shiftKeys.insert(shiftKeys.end(), {na, nb, nc});
    shifts.push_back(boxA * na + boxB * nb + boxC * nc);
    return (int) shifts.size() - 1;
}

void HertzForceImpl::build(const vector<Vec3>& positions, Workers* pool) {
    const int n = (int) positions.size();
    const double reach = 2 * maxRadius + skin;
    const bool space = dimension == 3;  // cells in space (3D), else in the plane (nz = 1)
    // Fractional coordinates in the plane (2D) or in space (3D).
    vector<double> fx(n), fy(n), fz(space ? n : 0);
    int ncx, ncy, ncz = 1;
    // (each particle on its own: in shares on the step's threads)
    if (periodic && !space) {
        forShares(pool, n, [&](int first, int last) {
            for (int i = first; i < last; i++) {
                const Vec3& p = positions[i];
                double sy = p[1] * invB;
                double sx = (p[0] - boxB[0] * sy) * invA;
                fx[i] = sx - std::floor(sx);
                fy[i] = sy - std::floor(sy);
            }
        });
        double tilt = 1.0 + std::fabs(boxB[0]) * invB;
        ncx = std::max(1, (int) std::floor(boxA[0] / (reach * tilt)));
        ncy = std::max(1, (int) std::floor(boxB[1] / reach));
    }
    else if (periodic) {
        // the reduced box a = (a_x, 0, 0), b = (b_x, b_y, 0), c = (c_x, c_y, c_z): a pair
        // within reach differs by less than reach / c_z in s_z, reach tiltY / b_y in s_y and
        // reach tiltX / a_x in s_x, so that cells this wide hold it in a 3 x 3 x 3 block
        forShares(pool, n, [&](int first, int last) {
            for (int i = first; i < last; i++) {
                const Vec3& p = positions[i];
                const double sz = p[2] * invC;
                const double sy = (p[1] - boxC[1] * sz) * invB;
                const double sx = (p[0] - boxB[0] * sy - boxC[0] * sz) * invA;
                fx[i] = sx - std::floor(sx);
                fy[i] = sy - std::floor(sy);
                fz[i] = sz - std::floor(sz);
            }
        });
        const double tiltY = 1.0 + std::fabs(boxC[1]) * invC;
        const double tiltX = 1.0 + std::fabs(boxB[0]) * invB * tiltY + std::fabs(boxC[0]) * invC;
        ncx = std::max(1, (int) std::floor(boxA[0] / (reach * tiltX)));
        ncy = std::max(1, (int) std::floor(boxB[1] / (reach * tiltY)));
        ncz = std::max(1, (int) std::floor(boxC[2] / reach));
    }
    else {
        const int axes = space ? 3 : 2;
        double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
        if (n > 0)
            for (int a = 0; a < axes; a++)
                lo[a] = hi[a] = positions[0][a];
        for (int i = 0; i < n; i++)
            for (int a = 0; a < axes; a++) {
                lo[a] = std::min(lo[a], positions[i][a]);
                hi[a] = std::max(hi[a], positions[i][a]);
            }
        double span[3] = {hi[0] - lo[0] + reach, hi[1] - lo[1] + reach, hi[2] - lo[2] + reach};
        ncx = std::max(1, std::min(1 << 14, (int) std::floor(span[0] / reach)));
        ncy = std::max(1, std::min(1 << 14, (int) std::floor(span[1] / reach)));
        if (space)
            ncz = std::max(1, std::min(1 << 14, (int) std::floor(span[2] / reach)));
        forShares(pool, n, [&](int first, int last) {
            for (int i = first; i < last; i++) {
                fx[i] = (positions[i][0] - lo[0]) / span[0];
                fy[i] = (positions[i][1] - lo[1]) / span[1];
                if (space)
                    fz[i] = (positions[i][2] - lo[2]) / span[2];
            }
        });
    }
    // The images within IMAGE_REACH boxes at their keys (nearImage), the others after.
    shifts.clear();
    shiftKeys.clear();
    for (int nc = -IMAGE_REACH; nc <= IMAGE_REACH; nc++)
        for (int nb = -IMAGE_REACH; nb <= IMAGE_REACH; nb++)
            for (int na = -IMAGE_REACH; na <= IMAGE_REACH; na++) {
                shiftKeys.insert(shiftKeys.end(), {na, nb, nc});
                shifts.push_back(boxA * na + boxB * nb + boxC * nc);
            }
    // At most a few cells per particle (a grain far from the others must not make the
    // grid huge): wider cells still hold every pair within reach in a 3 x 3 (x 3) block.
    while ((long) ncx * ncy * ncz > 4L * n + 64) {
        ncx = std::max(1, ncx / 2);
        ncy = std::max(1, ncy / 2);
        ncz = std::max(1, ncz / 2);
    }
    // Bin the particles (counting sort by cell).
    const int ncells = ncx * ncy * ncz;
    vector<int> cell(n), cellStart(ncells + 1, 0), order(n);
    for (int i = 0; i < n; i++) {
        int cx = std::min(ncx - 1, std::max(0, (int) (fx[i] * ncx)));
        int cy = std::min(ncy - 1, std::max(0, (int) (fy[i] * ncy)));
        int cz = space ? std::min(ncz - 1, std::max(0, (int) (fz[i] * ncz))) : 0;
        cell[i] = cx + ncx * (cy + ncy * cz);
        cellStart[cell[i] + 1]++;
    }
    for (int c = 0; c < ncells; c++)
        cellStart[c + 1] += cellStart[c];
    {
        vector<int> fill(cellStart.begin(), cellStart.end() - 1);
        for (int i = 0; i < n; i++)
            order[fill[cell[i]]++] = i;
    }
    // Candidate pairs: for each particle (at u in order), those after it in order in its
    // cell's 3 x 3 (x 3) block, where the cells x - 1 .. x + 1 of each row of the block
    // lie together in order (one range of it, two where the row wraps): every pair within
    // the block once, from the first of the two in order.  In shares of the cells on the
    // step's threads (each share its own candidates, kept without a branch: each written
    // and the count advanced where it is within reach, an unpredictable test), joined in
    // the shares' order: the same candidates in the same order for any number of threads.
    const int shareCount = pool != nullptr ? pool->size() : 1;
    if ((int) shareCandidates.size() < shareCount)
        shareCandidates.resize(shareCount);
    const CandidateGrid grid{positions.data(), radii.data(), order.data(), skin, periodic, space,
                             boxA, boxB, boxC, invA, invB, invC};
    auto candidates = [&](int t) {
        int firstCell, lastCell;
        share(ncells, shareCount, t, firstCell, lastCell);
        vector<int>& found = shareCandidates[t];  // i, j, n_a, n_b, n_c of each
        size_t kept = 0;
        for (int c = firstCell; c < lastCell; c++) {
            const int cx = c % ncx, cy = (c / ncx) % ncy, cz = c / (ncx * ncy);
            int lows[18], highs[18], rows = 0, seen[9];  // the block's ranges of order
            int distinct = 0;
            for (int dz = (space ? -1 : 0); dz <= (space ? 1 : 0); dz++)
                for (int dy = -1; dy <= 1; dy++) {
                    int y = cy + dy, z = cz + dz;
                    if (periodic) {
                        y = (y + ncy) % ncy;
                        z = (z + ncz) % ncz;
                    }
                    else if (y < 0 || y >= ncy || z < 0 || z >= ncz)
                        continue;
                    const int row = y + ncy * z;
                    if (std::find(seen, seen + distinct, row) != seen + distinct)
                        continue;  // (a grid of fewer than 3 rows: the same row twice)
                    seen[distinct++] = row;
                    const int base = ncx * row;
                    auto range = [&](int x0, int x1) {  // cells x0 .. x1 of the row
                        lows[rows] = cellStart[base + x0];
                        highs[rows++] = cellStart[base + x1 + 1];
                    };
                    if (!periodic)
                        range(std::max(0, cx - 1), std::min(ncx - 1, cx + 1));
                    else if (ncx <= 3)
                        range(0, ncx - 1);  // the whole row
                    else if (cx == 0) {
                        range(0, 1);
                        range(ncx - 1, ncx - 1);
                    }
                    else if (cx == ncx - 1) {
                        range(0, 0);
                        range(ncx - 2, ncx - 1);
                    }
                    else
                        range(cx - 1, cx + 1);
                }
            size_t most = kept + 1;
            for (int r = 0; r < rows; r++)
                most += (size_t) (highs[r] - lows[r]) * (cellStart[c + 1] - cellStart[c]);
            if (found.size() < 5 * most)  // room for every candidate of the cell
                found.resize(5 * std::max(most, found.size() / 5 * 2));
            kept = cellCandidates(grid, cellStart[c], cellStart[c + 1], lows, highs, rows, found.data(), kept);
        }
        shareKept[t] = kept;
    };
    shareKept.assign(shareCount, 0);
    if (pool != nullptr)
        pool->run(candidates);
    else
        candidates(0);
    // The CSR list: the pairs sorted by their first particle and, for each, by the second
    // (placed by i, then each grain's few sorted by j).  The order is the pairs' own, not
    // that of the cells at the build, so that the forces' sums do not depend on where the
    // list was built: a run resumed from a checkpoint (the list built anew) goes on to the
    // bit.  On the threads the counts and places by i are taken with atomic additions:
    // which thread places a pair first changes only the order within a grain, sorted after.
    start.assign(n + 1, 0);
    int* const counts = start.data();
    auto count = [&](int t) {
        const int* const slot = shareCandidates[t].data();
        for (size_t k = 0; k < shareKept[t]; k++)
            if (pool != nullptr)
                __atomic_fetch_add(&counts[slot[5 * k] + 1], 1, __ATOMIC_RELAXED);
            else
                counts[slot[5 * k] + 1]++;
    };
    if (pool != nullptr)
        pool->run(count);
    else
        count(0);
    for (int i = 0; i < n; i++)
        start[i + 1] += start[i];
    entries.resize(start[n]);
    vector<int> fill(start.begin(), start.end() - 1);
    farImages.resize(shareCount);
    auto place = [&](int t) {
        const int* const slot = shareCandidates[t].data();
        int* const places = fill.data();
        farImages[t].clear();
        for (size_t k = 0; k < shareKept[t]; k++) {
            const int* const pair = slot + 5 * k;
            const int i = pair[0], j = pair[1];
            const int at = pool != nullptr ? __atomic_fetch_add(&places[i], 1, __ATOMIC_RELAXED) : places[i]++;
            const int key = nearImage(pair[2], pair[3], pair[4]);
            entries[at] = ListEntry{j, key, 1.0 / (radii[i] + radii[j])};
            if (key < 0)  // its image found after, in order
                farImages[t].insert(farImages[t].end(), {at, pair[2], pair[3], pair[4]});
        }
    };
    if (pool != nullptr)
        pool->run(place);
    else
        place(0);
    for (int t = 0; t < shareCount; t++)
        for (size_t k = 0; k < farImages[t].size(); k += 4) {
            const int* const far = farImages[t].data() + k;
            entries[far[0]].image = image(far[1], far[2], far[3]);
        }
    ListEntry* const listed = entries.data();
    const int* const from = start.data();
    forShares(pool, n, [=](int first, int last) {  // each grain's pairs by j (a few: insertion)
        for (int i = first; i < last; i++) {
            if (from[i + 1] - from[i] > 16) {  // (many: a sort)
                std::sort(listed + from[i], listed + from[i + 1],
                          [](const ListEntry& x, const ListEntry& y) { return x.j < y.j; });
                continue;
            }
            for (int k = from[i] + 1; k < from[i + 1]; k++) {
                const ListEntry e = listed[k];
                int u = k;
                for (; u > from[i] && listed[u - 1].j > e.j; u--)
                    listed[u] = listed[u - 1];
                listed[u] = e;
            }
        }
    });
    entryOwner.resize(entries.size());
    for (int i = 0; i < n; i++)
        std::fill(entryOwner.begin() + start[i], entryOwner.begin() + start[i + 1], i);
    maxChunkEntries = 0;
    for (int c = 0; c * CHUNK < n; c++)
        maxChunkEntries = std::max(maxChunkEntries, start[std::min(n, (c + 1) * CHUNK)] - start[c * CHUNK]);
    plannedFor = 0;  // the threads' shares are planned again (plan)
    builtPositions = positions;
    builtA = boxA;
    builtB = boxB;
    builtC = boxC;
    built = true;
}

namespace {

/* The law's constants, as the lanes take them. */
struct Law {
    double alpha, K, coefficient;
    DampingLaw damping;
    bool clipped;
};

/* The pairs of one block in SIMD lanes: from the gathered separations d (x, y, z), the
 * velocities' differences w and 1/sigma q, each pair's force on j (over K) into f (x, y,
 * z, stride apart) and, Damped, its damping force (K included) into g; the block's energy
 * (over K) and power returned through energy and power.  Every pair is computed, the
 * contacts (r^2 q^2 < 1, r > 0: the serial loop's test) selected: a pair apart gives 0, not
 * its NaN or inf.  The same products in the same order as the serial loop had, one by one
 * (this file is compiled without contraction to fused multiply-adds), so that any lane
 * width gives the same bits. */
template <bool Hertz, bool Damped, DampingLaw Kind = NO_DAMPING, bool Clipped = false>
inline __attribute__((always_inline)) void lanesBody(const double* d, int m, const Law& law,
                                                     double* f, double* g, size_t stride,
                                                     double& energyOut, double& powerOut) {
    // d: x, y, z, 1/sigma, then (Damped) the velocities' x, y, z, stride apart; f and g too
    const double* const dx = d;
    const double* const dy = d + stride;
    const double* const dz = d + 2 * stride;
    const double* const dq = d + 3 * stride;
    const double* const wx = d + 4 * stride;
    const double* const wy = d + 5 * stride;
    const double* const wz = d + 6 * stride;
    double* const fx = f;
    double* const fy = f + stride;
    double* const fz = f + 2 * stride;
    double* const gx = g;
    double* const gy = g + stride;
    double* const gz = g + 2 * stride;
    const double alpha = law.alpha;
    double energy = 0, power = 0;
#pragma omp simd reduction(+ : energy, power)
    for (int t = 0; t < m; t++) {
        const double x = dx[t], y = dy[t], z = dz[t], q = dq[t];
        const double r2 = x * x + y * y + z * z;
        const bool touching = (r2 * q * q < 1.0) & (r2 != 0);
        const double r = std::sqrt(r2);
        const double s = 1.0 - r * q;
        const double power_ = strainPower(s, alpha, Hertz);
        // computed for every pair, then selected (a select, not a branch: the arithmetic of
        // a pair apart, NaN or inf, is never used)
        const double e = pairEnergy(s, power_);
        const double over = forceOverDistance(alpha, q, power_, r);
        energy += touching ? e : 0.0;
        const double c = touching ? over : 0.0;
        fx[t] = x * c;
        fy[t] = y * c;
        fz[t] = z * c;
        if (Damped) {  // internal/HertzPair.h: F_d from the rate of closing -dr/dt
            const double closing = -(x * wx[t] + y * wy[t] + z * wz[t]) / r;
            // the law and clipping constant in each instance: no branch left in the lanes
            const double fd = dampingForce(Kind == NO_DAMPING ? law.damping : Kind, law.coefficient,
                                           Kind == NO_DAMPING ? law.clipped : Clipped, law.K, alpha,
                                           q, s, strainRoot(s, alpha, Hertz), closing);
            const double p = fd * closing, h0 = fd / r;
            power += touching ? p : 0.0;
            const double h = touching ? h0 : 0.0;  // on j, apart where fd > 0
            gx[t] = x * h;
            gy[t] = y * h;
            gz[t] = z * h;
        }
    }
    energyOut = energy;
    powerOut = power;
}

/* Hertz's 5/2 (square roots in lanes), compiled twice where the build is portable on
 * x86-64 (GRANULAR_PAIR_CLONES, at the top of the file). */
GRANULAR_PAIR_CLONES
void hertzLanes(const double* d, int m, const Law& law, double* f, size_t stride, double& energy) {
    double power;
    lanesBody<true, false>(d, m, law, f, f, stride, energy, power);
}

#define GRANULAR_DAMPED_LANES(name, kind, clipped)                                              \
    GRANULAR_PAIR_CLONES                                                                        \
    void name(const double* d, int m, const Law& law, double* f, double* g, size_t stride,    \
              double& energy, double& power) {                                                  \
        lanesBody<true, true, kind, clipped>(d, m, law, f, g, stride, energy, power);           \
    }
GRANULAR_DAMPED_LANES(viscoelasticLanes, VISCOELASTIC, false)
GRANULAR_DAMPED_LANES(clippedViscoelasticLanes, VISCOELASTIC, true)
GRANULAR_DAMPED_LANES(dashpotLanes, DASHPOT, false)
GRANULAR_DAMPED_LANES(clippedDashpotLanes, DASHPOT, true)

/* Hertz's 5/2 with a damping, the instance of its law and clipping. */
void dampedHertzLanes(const double* d, int m, const Law& law, double* f, double* g, size_t stride,
                      double& energy, double& power) {
    if (law.damping == VISCOELASTIC)
        (law.clipped ? clippedViscoelasticLanes : viscoelasticLanes)(d, m, law, f, g, stride, energy, power);
    else if (law.damping == DASHPOT)
        (law.clipped ? clippedDashpotLanes : dashpotLanes)(d, m, law, f, g, stride, energy, power);
    else
        lanesBody<true, true>(d, m, law, f, g, stride, energy, power);
}

/* Any other alpha: pow, one pair at a time (the same selection). */
void otherLanes(const double* d, int m, const Law& law, double* f, double* g, size_t stride,
                double& energy, double& power, bool damped) {
    if (damped)
        lanesBody<false, true>(d, m, law, f, g, stride, energy, power);
    else
        lanesBody<false, false>(d, m, law, f, f, stride, energy, power);
}

} // namespace

namespace {

/* The lanes of m gathered pairs (d, stride apart) into f (and g), their sums added to
 * energy (and power). */
inline long lanes(const double* d, int m, const Law& law, bool hertz, bool damped, double* f,
                  double* g, size_t stride, double& energy, double& power) {
    double e = 0, p = 0;

    if (!hertz)
        otherLanes(d, m, law, f, g, stride, e, p, damped);
    else if (damped)
        dampedHertzLanes(d, m, law, f, g, stride, e, p);
    else
        hertzLanes(d, m, law, f, stride, e);
    long touching = 0;  // the pairs with a force (for the choice of lanes, not the results)
    for (int t = 0; t < m; t++)
        touching += (f[t] != 0) | (f[stride + t] != 0) | (f[2 * stride + t] != 0);
    energy += e;
    power += p;
    return touching;
}

} // namespace

bool HertzForceImpl::displaced(const vector<Vec3>& positions, int first, int last) const {
    // whether a grain first..last-1 moved by more than skin/2 since the list was built:
    // the largest squared displacement, in lanes (no early exit, no branch)
    const Vec3* const x = positions.data();
    const Vec3* const x0 = builtPositions.data();
    double largest = 0;
#pragma omp simd reduction(max : largest)
    for (int i = first; i < last; i++) {
        const double dx = x[i][0] - x0[i][0], dy = x[i][1] - x0[i][1], dz = x[i][2] - x0[i][2];
        const double d2 = dx * dx + dy * dy + dz * dz;
        largest = largest > d2 ? largest : d2;
    }
    return largest > 0.25 * skin * skin;  // (skin/2)^2
}

int HertzForceImpl::scratchStride() const {
    // the arrays of a thread's scratch, this many doubles apart: not a multiple of a page's
    // fraction, so that its streams do not alias in the caches
    return ((std::max(maxChunkEntries, BLOCK) + 7) / 8) * 8 + 24;
}

void HertzForceImpl::plan(int count) {
    // The threads' shares: contiguous chunks of CHUNK grains, about equal in entries; the
    // pairs that cross from one share into a later one, computed first (pass 1) so that
    // each grain gets its sum in the serial order.
    if (plannedFor == count)
        return;
    plannedFor = count;
    const int n = (int) start.size() - 1;
    const int chunks = (n + CHUNK - 1) / CHUNK;
    chunkEnergy.assign(chunks, 0.0);
    chunkPower.assign(chunks, 0.0);
    grainBounds.assign(count + 1, n);
    grainBounds[0] = 0;
    for (int t = 1, c = 0; t < count; t++) {
        const long target = (long) entries.size() * t / count;
        while (c < chunks && start[std::min(n, c * CHUNK)] < target)
            c++;
        grainBounds[t] = std::min(n, c * CHUNK);
    }
    crossing.clear();
    crossOut.assign(count + 1, 0);
    for (int t = 0; t < count; t++) {
        for (int k = start[grainBounds[t]]; k < start[grainBounds[t + 1]]; k++)
            if (entries[k].j >= grainBounds[t + 1])
                crossing.push_back(k);
        crossOut[t + 1] = (int) crossing.size();
    }
    // into each share, in order of (j, i): a stable sort by j of the pairs' order
    arrivingCross.resize(crossing.size());
    std::iota(arrivingCross.begin(), arrivingCross.end(), 0);
    std::stable_sort(arrivingCross.begin(), arrivingCross.end(),
                     [&](int a, int b) { return entries[crossing[a]].j < entries[crossing[b]].j; });
    crossIn.assign(count + 1, (int) crossing.size());
    crossIn[0] = 0;
    for (int t = 1, c = 0; t < count; t++) {
        while (c < (int) crossing.size() && entries[crossing[arrivingCross[c]]].j < grainBounds[t])
            c++;
        crossIn[t] = c;
    }
    crossForce.resize(3 * crossing.size());
    crossDamping.resize(3 * crossing.size());
    scratch.resize((size_t) count * 13 * scratchStride());
    contacts.assign(count, 0);
    moved.assign(count, 0);
}

template <bool Damped>
void HertzForceImpl::crossPairs(const vector<Vec3>& positions, const Vec3* velocities, int first,
                                int last, double* d) {
    // pass 1: the crossing pairs first..last-1, in blocks, into crossForce (crossDamping)
    const bool hertz = isHertz(alpha);
    const Law law{alpha, K, dampingCoefficient, dampingLaw, dampingClipped};
    const size_t stride = scratchStride();
    double* const f = d + 7 * stride;
    double* const g = d + 10 * stride;
    for (int c0 = first; c0 < last; c0 += BLOCK) {
        const int m = std::min(BLOCK, last - c0);
        for (int t = 0; t < m; t++) {
            const int k = crossing[c0 + t];
            const ListEntry& e = entries[k];
            const int i = entryOwner[k];
            const Vec3 sep = positions[e.j] - positions[i] - shifts[e.image];
            d[t] = sep[0];
            d[stride + t] = sep[1];
            d[2 * stride + t] = sep[2];
            d[3 * stride + t] = e.invSigma;
            if (Damped) {
                const Vec3 w = velocities[e.j] - velocities[i];
                d[4 * stride + t] = w[0];
                d[5 * stride + t] = w[1];
                d[6 * stride + t] = w[2];
            }
        }
        double energy = 0, power = 0;  // those of the share that owns the pair (pass 2)
        lanes(d, m, law, hertz, Damped, f, g, stride, energy, power);
        for (int t = 0; t < m; t++) {
            for (int a = 0; a < 3; a++)
                crossForce[3 * (c0 + t) + a] = f[a * stride + t];
            if (Damped)
                for (int a = 0; a < 3; a++)
                    crossDamping[3 * (c0 + t) + a] = g[a * stride + t];
        }
    }
}

template <int Dim, bool Damped, bool Split, bool Count>
double HertzForceImpl::scalarPairs(const vector<Vec3>& positions, const Vec3* velocities, int first,
                                   int last, int high, Vec3* forces, Vec3* damping, double& power,
                                   long& touching) const {
    // grains first..last-1 of a share ending at high, one pair at a time (those apart
    // skipped): the lanes' products, one by one; their energy returned (times K: the
    // caller's).  Dim components of each vector (2: the plane, whose z the lanes carry as
    // exact zeros, so that both give the same bits; 3: space), in Vec3's order of sums:
    // (x x + y y) + z z.
    static_assert(Dim == 2 || Dim == 3, "the plane or space");
    const Vec3* const x = positions.data();
    const Vec3* const v = velocities;
    Vec3* const fo = forces;
    Vec3* const go = damping;
    const ListEntry* const listed = entries.data();
    const int* const from = start.data();
    const Vec3* const images = shifts.data();
    const bool hertz = isHertz(alpha);
    double energy = 0;
    long count = 0;
    for (int i = first; i < last; i++) {
        double pi[Dim], vi[Dim], fi[Dim], di[Dim];
        for (int a = 0; a < Dim; a++) {
            pi[a] = x[i][a];
            vi[a] = Damped ? v[i][a] : 0.0;
            fi[a] = di[a] = 0.0;
        }
        for (int k = from[i]; k < from[i + 1]; k++) {
            const ListEntry e = listed[k];
            const Vec3& shift = images[e.image];  // the minimum image found when the list was built
            double d[Dim];
            for (int a = 0; a < Dim; a++)
                d[a] = x[e.j][a] - pi[a] - shift[a];
            double r2 = d[0] * d[0];
            for (int a = 1; a < Dim; a++)
                r2 += d[a] * d[a];
            const double q = e.invSigma;
            if (r2 * q * q >= 1.0 || r2 == 0)  // apart, or a grain on itself
                continue;
            if (Count)
                count++;
            const double r = std::sqrt(r2);
            const double s = 1.0 - r * q;
            const double power_ = strainPower(s, alpha, hertz);
            energy += pairEnergy(s, power_);
            const double c = forceOverDistance(alpha, q, power_, r);  // on j, d c (times K below)
            const bool ours = !Split || e.j < high;  // else pass 1 gave it to its share
            for (int a = 0; a < Dim; a++) {
                if (ours)
                    fo[e.j][a] += d[a] * c;
                fi[a] -= d[a] * c;
            }
            if (Damped) {  // internal/HertzPair.h: F_d from the rate of closing -dr/dt
                double dw = d[0] * (v[e.j][0] - vi[0]);
                for (int a = 1; a < Dim; a++)
                    dw += d[a] * (v[e.j][a] - vi[a]);
                const double closing = -dw / r;
                const double fd = dampingForce(dampingLaw, dampingCoefficient, dampingClipped, K,
                                               alpha, q, s, strainRoot(s, alpha, hertz), closing);
                power += fd * closing;
                const double h = fd / r;  // on j, apart where fd > 0 (K included)
                for (int a = 0; a < Dim; a++) {
                    if (ours)
                        go[e.j][a] += d[a] * h;
                    di[a] -= d[a] * h;
                }
            }
        }
        for (int a = 0; a < Dim; a++) {  // complete: every pair (i', i) has i' < i
            fo[i][a] += fi[a];
            if (Damped)
                go[i][a] += di[a];
        }
    }
    touching += count;
    return energy;
}

template <int Dim, bool Damped>
double HertzForceImpl::scalarChunk(const vector<Vec3>& positions, const Vec3* velocities, int first,
                                   int last, int high, bool split, bool count, Vec3* forces,
                                   Vec3* damping, double& power, long& touching) const {
    if (split)
        return count ? scalarPairs<Dim, Damped, true, true>(positions, velocities, first, last, high, forces,
                                                            damping, power, touching)
                     : scalarPairs<Dim, Damped, true, false>(positions, velocities, first, last, high, forces,
                                                             damping, power, touching);
    return count ? scalarPairs<Dim, Damped, false, true>(positions, velocities, first, last, high, forces,
                                                         damping, power, touching)
                 : scalarPairs<Dim, Damped, false, false>(positions, velocities, first, last, high, forces,
                                                          damping, power, touching);
}

template <bool Damped>
void HertzForceImpl::pairs(const vector<Vec3>& positions, const Vec3* velocities, int t, Vec3* forces,
                           Vec3* damping, double* d) {
    // pass 2: the share t's grains, their sums in the serial loop's order: the pairs (i, k)
    // from earlier shares (pass 1's), then, chunk by chunk in lanes, those of the share in
    // order of i, each grain's own (k, j) summed apart and added once
    const bool hertz = isHertz(alpha);
    const bool scaled = K != 1.0;
    const Law law{alpha, K, dampingCoefficient, dampingLaw, dampingClipped};
    const size_t stride = scratchStride();
    double* const f = d + 7 * stride;
    double* const g = d + 10 * stride;
    const int low = grainBounds[t], high = grainBounds[t + 1];
    std::fill(forces + low, forces + high, Vec3());
    if (Damped)
        std::fill(damping + low, damping + high, Vec3());
    for (int a = crossIn[t]; a < crossIn[t + 1]; a++) {
        const int c = arrivingCross[a];
        const int j = entries[crossing[c]].j;
        forces[j] += Vec3(crossForce[3 * c], crossForce[3 * c + 1], crossForce[3 * c + 2]);
        if (Damped)
            damping[j] += Vec3(crossDamping[3 * c], crossDamping[3 * c + 1], crossDamping[3 * c + 2]);
    }
    if (!inLanes) {  // the pairs one at a time, those apart skipped: the same products
        long touching = 0;
        for (int c0 = low; c0 < high; c0 += CHUNK) {
            const int c1 = std::min(high, c0 + CHUNK);
            double power = 0;
            // (the last share, whose pairs all stay in it; the contacts counted for the
            // choice of the loop's form at one evaluation in COUNT_EVERY only)
            const bool split = high < (int) positions.size(), count = evaluations % COUNT_EVERY == 0;
            chunkEnergy[c0 / CHUNK] =
                dimension == 2 ? scalarChunk<2, Damped>(positions, velocities, c0, c1, high, split, count,
                                                        forces, damping, power, touching)
                               : scalarChunk<3, Damped>(positions, velocities, c0, c1, high, split, count,
                                                        forces, damping, power, touching);
            chunkPower[c0 / CHUNK] = power;
        }
        if (scaled)  // times K, once each grain is complete
            for (int i = low; i < high; i++)
                forces[i] *= K;
        contacts[t] = touching;
        return;
    }
    long touching = 0;
    for (int c0 = low; c0 < high; c0 += CHUNK) {
        const int c1 = std::min(high, c0 + CHUNK);
        const int k0 = start[c0];
        const int m = start[c1] - k0;
        for (int i = c0; i < c1; i++) {  // the separations, gathered
            const Vec3 pi = positions[i];
            Vec3 vi;
            if (Damped)
                vi = velocities[i];
            for (int k = start[i]; k < start[i + 1]; k++) {
                const ListEntry& e = entries[k];
                const int u = k - k0;
                const Vec3 sep = positions[e.j] - pi - shifts[e.image];
                d[u] = sep[0];
                d[stride + u] = sep[1];
                d[2 * stride + u] = sep[2];
                d[3 * stride + u] = e.invSigma;
                if (Damped) {
                    const Vec3 w = velocities[e.j] - vi;
                    d[4 * stride + u] = w[0];
                    d[5 * stride + u] = w[1];
                    d[6 * stride + u] = w[2];
                }
            }
        }
        double energy = 0, power = 0;
        touching += lanes(d, m, law, hertz, Damped, f, g, stride, energy, power);
        chunkEnergy[c0 / CHUNK] = energy;
        chunkPower[c0 / CHUNK] = power;
        for (int i = c0; i < c1; i++) {  // each pair on j (zeros for those apart), then i's own on i
            Vec3 fi, gi;
            for (int k = start[i]; k < start[i + 1]; k++) {
                const int u = k - k0, j = entries[k].j;
                const Vec3 fk(f[u], f[stride + u], f[2 * stride + u]);
                if (j < high)  // else pass 1 gave it to its share
                    forces[j] += fk;
                fi -= fk;
                if (Damped) {
                    const Vec3 gk(g[u], g[stride + u], g[2 * stride + u]);
                    if (j < high)
                        damping[j] += gk;
                    gi -= gk;
                }
            }
            forces[i] += fi;  // complete: every pair (i', i) has i' < i
            if (scaled)
                forces[i] *= K;
            if (Damped)
                damping[i] += gi;
        }
    }
    contacts[t] = touching;
}

int HertzForceImpl::minimumGrains() const {
    return threadGrains;
}

Workers* HertzForceImpl::workers(int n) {
    if (threads <= 1 || onDevice || n < (long) threads * threadGrains)
        return nullptr;
    if (!pool)
        pool.reset(new Workers(threads));
    return pool.get();
}

/* The contact sums over the list, in a pass of their own (ContactPass: the forces' pass
 * stays the same code, so that an evaluation with sums gives the forces of any other, bit
 * for bit; the contact criterion is the Python path's, exactly). */
void HertzForceImpl::sumPairs(const vector<Vec3>& positions, ContactSums& sums) {
    contactPass.sum(ListView{entries, entryOwner, shifts, radii}, positions, K, alpha, sums);
}

double HertzForceImpl::computeForce(ContextImpl& context, const vector<Vec3>& positions, vector<Vec3>& forces) {
    readBox(context);
    if (remembering) {
        memoPositions = positions;
        context.getPeriodicBoxVectors(memoA, memoB, memoC);
    }
    const int n = (int) positions.size();
    Workers* threadsOf = workers(n);
    const bool fresh = listStale(positions);
    if (fresh)
        build(positions, threadsOf);
    checkMoves = !fresh;
    const bool damped = dampingVelocities != nullptr && dampingOut != nullptr && damps();
    if (damped) {
        if (dampingVelocities->size() != positions.size())
            throw OpenMMException("HertzForce: the damping's velocities are not one a grain");
        dampingOut->resize(n);
    }
    const Vec3* v = damped ? dampingVelocities->data() : nullptr;
    const int count = threadsOf != nullptr ? threadsOf->size() : 1;
    plan(count);
    auto first = [&](int t) {  // pass 1: the pairs that cross into a later share
        if (checkMoves)  // (and the share's grains moved by more than skin/2)
            moved[t] = displaced(positions, grainBounds[t], grainBounds[t + 1]);
        double* d = scratch.data() + (size_t) t * 13 * scratchStride();  // (the list's, if built anew)
        if (damped)
            crossPairs<true>(positions, v, crossOut[t], crossOut[t + 1], d);
        else
            crossPairs<false>(positions, v, crossOut[t], crossOut[t + 1], d);
    };
    auto second = [&](int t) {  // pass 2: the shares' grains
        double* d = scratch.data() + (size_t) t * 13 * scratchStride();  // (the list's, if built anew)
        if (damped)
            pairs<true>(positions, v, t, forces.data(), dampingOut->data(), d);
        else
            pairs<false>(positions, v, t, forces.data(), nullptr, d);
    };
    moved.assign(count, 0);
    if (threadsOf != nullptr)
        threadsOf->run(first);
    else if (checkMoves)
        moved[0] = displaced(positions, 0, n);
    if (std::find(moved.begin(), moved.end(), 1) != moved.end()) {  // the list is stale:
        build(positions, threadsOf);                                 // pass 1 again
        plan(count);
        checkMoves = false;
        if (threadsOf != nullptr)
            threadsOf->run(first);
    }
    if (threadsOf != nullptr)
        threadsOf->run(second);
    else
        second(0);
    // lanes or one pair at a time next: by the share of the listed pairs in contact now
    // (either gives the same forces to the bit; a function of the state, not the threads)
    if (inLanes || evaluations % COUNT_EVERY == 0) {  // (the lanes count at every one)
        long touching = 0;
        for (const long c : contacts)
            touching += c;
        inLanes = loopForm == 1 || (loopForm == 0 && (double) touching > LANES_SHARE * (double) entries.size());
    }
    evaluations++;
    double energy = 0;  // the chunks' sums in order: the same for any number of threads
    dissipation = 0;
    for (const double e : chunkEnergy)
        energy += e;
    if (damped)
        for (const double p : chunkPower)
            dissipation += p;
    if (collect != nullptr)  // a report's evaluation
        sumPairs(positions, *collect);
    energyOfLast = K * energy;
    return energyOfLast;
}

int deviceKernelCount() {
    return HertzForceImpl::deviceKernels.load();
}

} // namespace GranularPlugin
