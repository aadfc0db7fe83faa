/* HertzForce's host implementation (Reference and CPU; on a GPU platform without the
 * device kernel too): a CustomCPPForceImpl over a Verlet neighbour list, which also hands
 * GranularVerletIntegrator its ForceMemo and ContactSummer (internal/ContactSums.h).  On a
 * GPU platform with the device kernel (HertzKernels.h, platforms/common) it hands the force
 * to that kernel instead.  Reduced units: lengths sigma, energies K. */
#ifndef GRANULAR_HERTZ_FORCE_IMPL_H_
#define GRANULAR_HERTZ_FORCE_IMPL_H_

#include "ContactPass.h"
#include "HertzForce.h"
#include "internal/ContactSums.h"
#include "internal/HertzPair.h"
#include "internal/Workers.h"

#include "openmm/Kernel.h"
#include "openmm/Vec3.h"
#include "openmm/internal/ContextImpl.h"
#include "openmm/internal/CustomCPPForceImpl.h"

#include <atomic>
#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

namespace GranularPlugin {

/* Pair loop over a Verlet list rebuilt when a grain has moved more than skin/2 or the
 * box has changed.  The list holds pairs with r < R_i + R_j + skin and, for each, the
 * periodic image found when it was built (it cannot change before the next rebuild: a
 * pair's minimum image moves only when its separation changes by half a box).
 * Candidates come from a grid of cells, in the plane for a 2D force and in space for a 3D
 * one (HertzForce::setDimension; fractional coordinates of the reduced box when periodic,
 * the positions' bounding box when not), each at least 2 max(R) + skin wide, and each
 * cell's 3 x 3 (2D) or 3 x 3 x 3 (3D) block, searched in shares of the cells on the
 * step's threads.  The list is the same set of pairs, in the same order, whatever the
 * grid and the threads: only the candidates' search depends on them.
 *
 * The step's threads (threads > 1, Workers: internal/Workers.h) each take a contiguous
 * share of the grains, whole chunks of CHUNK grains about equal in listed pairs; the
 * integrator runs its loops on the same threads (StepThreads).  The pair loop then runs
 * in two passes (HertzForceImpl.cpp): the first computes the pairs (i, j) whose j lies
 * in a later share than i; the second, each share on its own, sums on each of its grains
 * k those of them that reach k, then the pairs of its own grains in order of i, each pair
 * on j as it comes and the sum of k's own pairs (k, j) on k once: every grain's forces in
 * the order of the serial loop over the list sorted by (i, j), and no thread writes
 * another's grains, so that any number of threads gives the forces, damping and (summed
 * by chunks) the energy of one, to the bit.  Pass 1 also looks for a grain of its share
 * moved by more than skin/2 since the list was built (then the list is built anew first).
 *
 * The pairs of a chunk are computed in SIMD lanes (their separations gathered, every
 * listed pair computed and those in contact selected with masks, no branch; compiled for
 * the baseline and for x86-64-v3, chosen when the library loads) where more than
 * LANES_SHARE of the listed pairs touched at the last evaluation, else one pair at a time
 * with those apart skipped (cheaper where the lanes' square roots and divisions would go
 * mostly to pairs apart: a lattice at rest, where the pairs touch within round-off).  Both
 * make the same products in the same order, without contraction, so that they give the
 * same bits: the choice changes no result.  The pair loop (both forms, the damping, the
 * threads) is the same for 2D and 3D: the lanes always work on the three components of
 * the separations, and z = 0 in 2D contributes exact zeros (x x + y y + 0 is x x + y y,
 * to the bit), so that a 3D force runs in the same SIMD lanes; the loop one pair at a
 * time carries the components of the force's dimension only (in 2D some 7 % faster on
 * the lattice of bench_threads.py, the same bits). */
class HertzForceImpl : public OpenMM::CustomCPPForceImpl, public ForceMemo, public ContactSummer,
                       public ContactDamper, public StepThreads {
public:
    explicit HertzForceImpl(const HertzForce& owner);
    ~HertzForceImpl();
    const HertzForce& getOwner() const { return owner; }
    /** The device kernel on a GPU platform that has one (usesDeviceKernel()), else the host path. */
    void initialize(OpenMM::ContextImpl& context) override;
    double calcForcesAndEnergy(OpenMM::ContextImpl& context, bool includeForces, bool includeEnergy,
                               int groups) override;
    /** Contexts whose HertzForce runs in a device kernel (made in this process). */
    static std::atomic<int> deviceKernels;
    double computeForce(OpenMM::ContextImpl& context, const std::vector<OpenMM::Vec3>& positions,
                        std::vector<OpenMM::Vec3>& forces) override;
    void enableMemo() override { memoEnabled = !onDevice; }
    void sumContacts(ContactSums* sums) override { collect = onDevice ? nullptr : sums; }
    bool sumHeld(OpenMM::ContextImpl& context, const std::vector<OpenMM::Vec3>& positions, int groups,
                 ContactSums& sums) override {
        if (onDevice || !holds(context, positions, groups))
            return false;
        sumPairs(positions, sums);  // the list of the evaluation that holds() speaks of
        return true;
    }
    int getDimension() const override { return dimension; }
    bool sumListed(const std::vector<OpenMM::Vec3>& positions, ContactSums& sums) override {
        if (onDevice || !built)
            return false;
        sumPairs(positions, sums);
        return true;
    }
    void setStepping(bool on) override { stepping = on; }
    void remember(OpenMM::ContextImpl& context, const std::vector<OpenMM::Vec3>& positions) override {
        if (!memoEnabled)
            return;
        memoPositions = positions;
        context.getPeriodicBoxVectors(memoA, memoB, memoC);
        memoValid = true;
    }
    double lastEnergy() const override { return energyOfLast; }
    bool evaluateInto(OpenMM::ContextImpl& context, int groups, const std::vector<OpenMM::Vec3>& positions,
                      std::vector<OpenMM::Vec3>& forces) override {
        if (onDevice || (groups & (1 << owner.getForceGroup())) == 0)
            return false;
        memoValid = false;  // as calcForcesAndEnergy: the earlier forces are gone
        computeForce(context, positions, forces);  // (sets every grain's force)
        return true;
    }
    bool damps() const override { return dampingLaw != NO_DAMPING; }
    void dampWith(const std::vector<OpenMM::Vec3>* velocities, std::vector<OpenMM::Vec3>* damping) override {
        dampingVelocities = velocities;
        dampingOut = damping;
    }
    double lastDissipation() const override { return dissipation; }
    /** The pool for n grains: threads > 1 and n >= minimumGrains() per thread, else nullptr. */
    Workers* workers(int n) override;
    /** The fewest grains per thread for which the threads are used (below, one thread). */
    int minimumGrains() const;
    bool holds(OpenMM::ContextImpl& context, const std::vector<OpenMM::Vec3>& positions, int groups) const override {
        if (!memoValid || (groups & (1 << owner.getForceGroup())) == 0)
            return false;
        OpenMM::Vec3 a, b, c;
        context.getPeriodicBoxVectors(a, b, c);
        // bit for bit (one memcmp: Vec3 is three doubles), not Vec3's == element by element
        static_assert(sizeof(OpenMM::Vec3) == 3 * sizeof(double), "Vec3 holds three doubles");
        return a == memoA && b == memoB && c == memoC && positions.size() == memoPositions.size()
               && std::memcmp(positions.data(), memoPositions.data(), positions.size() * sizeof(OpenMM::Vec3)) == 0;
    }
private:
    bool memoEnabled = false, stepping = false, remembering = false, memoValid = false;
    double energyOfLast = NAN;  // K: the potential energy of the last evaluation on the host
    ContactSums* collect = nullptr;  // where the next evaluations sum their contacts
    std::vector<OpenMM::Vec3> memoPositions;
    OpenMM::Vec3 memoA, memoB, memoC;
    void readBox(OpenMM::ContextImpl& context);
    bool listStale(const std::vector<OpenMM::Vec3>& positions) const;
    /* The list at these positions, its candidates on pool's threads (nullptr: one). */
    void build(const std::vector<OpenMM::Vec3>& positions, Workers* pool);
    /* Pass 2 one pair at a time: grains first..last-1 of the share that ends at high
     * (Dim: the components the loop carries, 2 for a 2D force, 3 for a 3D one; Split:
     * before the last grain; Count: the contacts counted into touching). */
    template <int Dim, bool Damped, bool Split, bool Count>
    double scalarPairs(const std::vector<OpenMM::Vec3>& positions, const OpenMM::Vec3* velocities,
                       int first, int last, int high, OpenMM::Vec3* forces, OpenMM::Vec3* damping,
                       double& power, long& touching) const;
    /* scalarPairs of the form split and count ask for. */
    template <int Dim, bool Damped>
    double scalarChunk(const std::vector<OpenMM::Vec3>& positions, const OpenMM::Vec3* velocities,
                       int first, int last, int high, bool split, bool count, OpenMM::Vec3* forces,
                       OpenMM::Vec3* damping, double& power, long& touching) const;
    /* Whether a grain first..last-1 moved by more than skin/2 since the list was built. */
    bool displaced(const std::vector<OpenMM::Vec3>& positions, int first, int last) const;
    /* Plan the shares of count threads (grainBounds, the crossing pairs) for this list. */
    void plan(int count);
    int scratchStride() const;
    /* Pass 1: the forces (Damped: and damping forces) of the crossing pairs first..last-1. */
    template <bool Damped>
    void crossPairs(const std::vector<OpenMM::Vec3>& positions, const OpenMM::Vec3* velocities, int first,
                    int last, double* scratch);
    /* Pass 2: the forces (times K) of share t's grains into forces (Damped: damping forces
     * into damping), each chunk's energy (power) into chunkEnergy (chunkPower). */
    template <bool Damped>
    void pairs(const std::vector<OpenMM::Vec3>& positions, const OpenMM::Vec3* velocities, int t,
               OpenMM::Vec3* forces, OpenMM::Vec3* damping, double* scratch);
    void sumPairs(const std::vector<OpenMM::Vec3>& positions, ContactSums& sums);
    const HertzForce& owner;
    std::vector<double> radii;
    double maxRadius, K, alpha, skin;
    int threads;
    int dimension;  // 2: cells in the plane, the box's third vector along z; 3: in space
    DampingLaw dampingLaw;
    double dampingCoefficient;
    bool dampingClipped;
    const std::vector<OpenMM::Vec3>* dampingVelocities = nullptr;  // dampWith's
    std::vector<OpenMM::Vec3>* dampingOut = nullptr;
    double dissipation = 0;  // K/tau: the power of the last evaluation with damping
    bool periodic;
    OpenMM::Vec3 boxA, boxB, boxC;
    double invA = 0, invB = 0, invC = 0;
    bool built = false;
    OpenMM::Vec3 builtA, builtB, builtC;
    std::vector<OpenMM::Vec3> shifts;           // the images: the near ones at nearImage's index, then the far
    std::vector<int> shiftKeys;         // (n_a, n_b, n_c) of each, flattened
    int image(int na, int nb, int nc);
    std::vector<OpenMM::Vec3> builtPositions;
    std::vector<int> start;      // CSR: entries[start[i]..start[i+1]) belong to particle i
    std::vector<ListEntry> entries;
    std::vector<int> entryOwner; // the particle i of each entry
    std::vector<std::vector<int>> shareCandidates;  // a share's (i, j, n_a, n_b, n_c) of each
    std::vector<size_t> shareKept;                  // the candidates each share kept
    std::vector<std::vector<int>> farImages;        // a share's (entry, n_a, n_b, n_c) beyond the near images
    int maxChunkEntries = 0;          // the most entries of a chunk of grains
    int plannedFor = 0;               // the threads the shares below are for (0: none)
    std::vector<int> grainBounds;     // share t: grains grainBounds[t] .. grainBounds[t + 1] - 1
    std::vector<int> crossing;        // the entries into a later share, in order
    std::vector<int> crossOut, crossIn;  // share t's in crossing, in arrivingCross
    std::vector<int> arrivingCross;   // crossing's indices in order of (j, i)
    std::vector<double> crossForce, crossDamping;  // pass 1: x, y, z of each crossing pair
    std::vector<double> chunkEnergy, chunkPower;   // pass 2: each chunk's sums
    std::vector<double> scratch;      // the gathered separations and forces, a thread
    std::vector<long> contacts;       // the pairs in contact each share found
    bool inLanes = true;              // the pair loop in SIMD lanes (else one pair at a time)
    long evaluations = 0;             // the evaluations on the host so far
    int loopForm = 0;                 // 0: lanes by the share in contact, 1: lanes, 2: one at a time
    int threadGrains = 0;             // minimumGrains()
    std::vector<char> moved;          // pass 1: a grain of the share moved by > skin/2
    bool checkMoves = true;           // pass 1 looks for such grains (not on a fresh list)
    ContactPass contactPass;  // the contact sums' scratch
    std::unique_ptr<Workers> pool;
    OpenMM::Kernel device;          // the device kernel, on a GPU platform that has one
    bool onDevice = false;
};

} // namespace GranularPlugin

#endif
