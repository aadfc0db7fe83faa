/* The helper threads of a step (HertzForce threads > 1): the pair loop's passes and the
 * integrator's loops run on them, in contiguous shares of the grains (one a thread), so
 * that no two shares write the same entry and the results depend neither on the number
 * of threads nor on which thread runs which share.
 *
 * Waking a sleeping thread costs ~100 us on a virtual machine (a third of the pair loop at
 * N = 16000), so a helper spins (yielding) for a while after each call and only then
 * sleeps on a condition variable; spinning yields, so a busy machine is not stalled the
 * way OpenMP's busy waiting stalls it.  The calling thread does share 0.
 *
 * Where another job holds a core, the system stops a helper in the middle of its share
 * for a time slice (milliseconds), and every call waits for it: measured on 2 cores with
 * a busy loop on one, N = 64000, a step on 2 threads took 1.4-2.4 times one thread's.  So
 * the pool watches whether its threads pay (ThreadsPay): it compares the time of its
 * calls with what the caller's own shares say one thread would have taken, and where the
 * threads lose, runs every share on the caller for a while, then tries the threads again.
 * The shares are the same either way, so this changes no result. */
#ifndef GRANULAR_WORKERS_H_
#define GRANULAR_WORKERS_H_

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>
#if defined(__linux__)
#include <pthread.h>
#include <sched.h>
#endif

namespace GranularPlugin {

/** Whether a pool's threads pay, from its calls' times (seconds): after each WINDOW of
 *  calls on the threads, if they took longer than one thread would have (estimated from
 *  the caller's own shares), the next BACKOFF calls run on the caller alone, BACKOFF
 *  doubling (up to LONGEST) while the threads keep losing and back to FIRST once they win.
 *  Wall-clock times choose only who runs the shares, never what they compute. */
class ThreadsPay {
public:
    static const int WINDOW = 128;
    static const long FIRST = 2048, LONGEST = 65536;
    /** Whether the next call runs on the threads (else every share on the caller). */
    bool threaded() const { return alone == 0; }
    /** A call made on the caller alone. */
    void aloneCall() {
        if (alone > 0)
            alone--;
    }
    /** A call made on the threads: it took seconds; one thread would have taken oneThread. */
    void threadedCall(double seconds, double oneThread) {
        spent += seconds;
        single += oneThread;
        if (++calls < WINDOW)
            return;
        if (spent > single) {  // the threads lost over this window
            alone = backoff;
            backoff = std::min(2 * backoff, LONGEST);
        }
        else
            backoff = FIRST;
        spent = single = 0;
        calls = 0;
    }
private:
    long alone = 0;       // calls still to run on the caller alone
    long backoff = FIRST;
    int calls = 0;        // in this window
    double spent = 0, single = 0;
};

class Workers {
public:
    /** threads, the caller's included; the calls' work in shares, SHARES a thread */
    explicit Workers(int threads) : count(SHARES * threads) {
#if defined(__linux__)
        if (sched_getaffinity(0, sizeof(allowed), &allowed) != 0)
            CPU_ZERO(&allowed);
#endif
        for (int t = 1; t < threads; t++)
            helpers.emplace_back([this]() { loop(); });
    }
    ~Workers() {
        {
            std::lock_guard<std::mutex> guard(lock);
            stop = true;
            generation++;
            wake.notify_all();  // (a helper that spins sees the generation by itself)
        }
        for (std::thread& helper : helpers)
            helper.join();
    }
    Workers(const Workers&) = delete;
    Workers& operator=(const Workers&) = delete;
    /** The shares of a call. */
    int size() const { return count; }
    /** Shares a thread: a helper the machine is slow to run, or that it stops in the
     *  middle of its share, holds back a fraction of the work only. */
    static const int SHARES = 4;
    /** work(t) for every share t = 0 .. size() - 1; returns when all are done.  The
     *  caller and the helpers claim the shares in turn, so that a helper the machine is
     *  slow to run leaves its share to the others (on a busy machine the call costs about
     *  what one thread would); which thread runs a share changes nothing of its result. */
    void run(const std::function<void(int)>& work) {
        if (!pays.threaded()) {  // every share on the caller, in order
            for (int t = 0; t < count; t++)
                work(t);
            pays.aloneCall();
            return;
        }
        const auto begin = std::chrono::steady_clock::now();
#if defined(__linux__)
        callerCpu.store(sched_getcpu(), std::memory_order_relaxed);
#endif
        task = &work;
        done.store(0, std::memory_order_relaxed);
        const unsigned long call = (unsigned long) generation.load(std::memory_order_relaxed) + 1;
        ticket.store(call << 32, std::memory_order_release);  // this call's shares, from 0
        {
            std::lock_guard<std::mutex> guard(lock);
            generation.store((long) call, std::memory_order_release);
            if (sleeping > 0)  // a helper still spinning sees the generation by itself
                wake.notify_all();
        }
        double busy = 0;  // the caller's shares: how many, and their time
        const int own = claim(call, &busy);
        while (done.load(std::memory_order_acquire) < count)
            std::this_thread::yield();
        const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
        // (a call whose shares the caller ran none of says nothing of one thread's time)
        pays.threadedCall(seconds, own > 0 ? busy / own * count : 0.0);
    }
private:
    /* Run the shares of call not claimed yet, one at a time; how many it ran (busy: the
     * caller's, their time added). */
    int claim(unsigned long call, double* busy = nullptr) {
        int ran = 0;
        unsigned long next = ticket.load(std::memory_order_acquire);
        while ((next >> 32) == call && (long) (next & 0xffffffffUL) < count) {
            if (!ticket.compare_exchange_weak(next, next + 1, std::memory_order_acq_rel))
                continue;  // next reloaded
            const auto begin = busy != nullptr ? std::chrono::steady_clock::now()
                                               : std::chrono::steady_clock::time_point();
            (*task)((int) (next & 0xffffffffUL));
            if (busy != nullptr)
                *busy += std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
            ran++;
            done.fetch_add(1, std::memory_order_release);
            next = ticket.load(std::memory_order_acquire);
        }
        return ran;
    }
    /* Keep a helper off the caller's CPU (Linux): the system now and then put a helper
     * on the CPU the caller runs on (waking it there, or balancing it there) and left the
     * two to share it for many steps (measured on 2 cores, N = 64000: two threads 1.35-1.45
     * times faster than one in some processes, 1.8-1.9 in others).  A helper that finds
     * itself on the caller's CPU at the start of a call moves to the process's other CPUs
     * (the affinity the process had when the pool was made, less that CPU). */
    void keepOffCaller() {
#if defined(__linux__)
        const int caller = callerCpu.load(std::memory_order_relaxed);
        if (caller < 0 || sched_getcpu() != caller || !CPU_ISSET(caller, &allowed)
                || CPU_COUNT(&allowed) < 2)
            return;
        cpu_set_t others = allowed;
        CPU_CLR(caller, &others);
        sched_setaffinity(0, sizeof(others), &others);  // (best effort)
#endif
    }
    void loop() {
        long seen = 0;
        while (true) {
            // spin (yielding) for a while, then sleep until the next call
            for (int k = 0; k < SPINS && generation.load(std::memory_order_acquire) == seen; k++)
                std::this_thread::yield();
            if (generation.load(std::memory_order_acquire) == seen) {
                std::unique_lock<std::mutex> guard(lock);
                sleeping++;
                wake.wait(guard, [&]() { return generation.load() != seen; });
                sleeping--;
            }
            seen = generation.load(std::memory_order_acquire);
            if (stop)
                return;
            keepOffCaller();
            claim((unsigned long) seen);
        }
    }
    static const int SPINS = 20000;
    const int count;  // shares
    std::vector<std::thread> helpers;
    std::mutex lock;
    std::condition_variable wake;
    std::atomic<long> generation{0};
    std::atomic<unsigned long> ticket{0};  // the call (high 32 bits) and its next share
    int sleeping = 0;  // helpers waiting on wake (under lock)
    std::atomic<int> done{0};
    const std::function<void(int)>* task = nullptr;
    std::atomic<bool> stop{false};
    ThreadsPay pays;  // the caller's only
    std::atomic<int> callerCpu{-1};  // the CPU the caller ran on at its last call
#if defined(__linux__)
    cpu_set_t allowed;  // the process's CPUs when the pool was made
#endif
};

/** The share [first, last) t of count in 0 .. n. */
inline void share(long n, int count, int t, int& first, int& last) {
    first = (int) (n * t / count);
    last = (int) (n * (t + 1) / count);
}

/** work(first, last) over 0 .. n in pool's contiguous shares (nullptr: at once, on the
 *  caller, the whole range). */
template <class Work>
void forShares(Workers* pool, int n, const Work& work) {
    if (pool == nullptr) {
        work(0, n);
        return;
    }
    const int threads = pool->size();
    pool->run([&](int t) {
        int first, last;
        share(n, threads, t, first, last);
        work(first, last);
    });
}

/** What the integrator asks of the force that holds the threads (HertzForceImpl): the
 *  pool its loops run on for n grains, or nullptr where one thread does (threads 1, or
 *  too few grains for threads to pay). */
class StepThreads {
public:
    virtual ~StepThreads() = default;
    virtual Workers* workers(int n) = 0;
};

} // namespace GranularPlugin

#endif
