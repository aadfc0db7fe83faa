/* The C entry points of GranularVerletIntegrator's reads and samplers (granularReadReport,
 * granularReadCurrents, granularSampleCurrents, granularSampleReports, granularTake,
 * granularReportUnavailable), for Python's ctypes: each takes the integrator's address and
 * returns an error's text instead of throwing across the C boundary. */
#include "GranularVerletIntegrator.h"

#include "openmm/OpenMMException.h"

#include <cstdio>
#include <exception>
#include <string>

using namespace OpenMM;

namespace {

/* The plugin's integrator at a SWIG `this` address, or an exception. */
GranularPlugin::GranularVerletIntegrator& verletAt(void* integrator) {
    auto* verlet = dynamic_cast<GranularPlugin::GranularVerletIntegrator*>(static_cast<Integrator*>(integrator));
    if (verlet == nullptr)
        throw OpenMMException("not the plugin's GranularVerletIntegrator");
    return *verlet;
}

} // namespace

/* The host read of a report (GranularVerletIntegrator::readReport), for Python's ctypes:
 * integrator is the address of the OpenMM::Integrator (SWIG's `this`).  Returns 0, or 1
 * with the reason in error (error_size bytes). */
extern "C" __attribute__((visibility("default"))) int granularReadReport(
        void* integrator, int sums, double* positions, double* velocities, double* forces,
        double* energy, double* out, char* error, int errorSize) {
    try {
        verletAt(integrator).readReport(sums != 0, positions, velocities, forces, energy, out);
        return 0;
    }
    catch (const std::exception& e) {
        std::snprintf(error, errorSize, "%s", e.what());
        return 1;
    }
}

/* The current densities (GranularVerletIntegrator::readCurrents), as granularReadReport. */
extern "C" __attribute__((visibility("default"))) int granularReadCurrents(
        void* integrator, double k1, int nk, double* out, char* error, int errorSize) {
    try {
        verletAt(integrator).readCurrents(k1, nk, out);
        return 0;
    }
    catch (const std::exception& e) {
        std::snprintf(error, errorSize, "%s", e.what());
        return 1;
    }
}

/* Start a sampler of the currents (sampleCurrents): its handle, or -1 with the reason in
 * error. */
extern "C" __attribute__((visibility("default"))) int granularSampleCurrents(
        void* integrator, double k1, int nk, int interval, int capacity, char* error, int errorSize) {
    try {
        return verletAt(integrator).sampleCurrents(k1, nk, interval, capacity);
    }
    catch (const std::exception& e) {
        std::snprintf(error, errorSize, "%s", e.what());
        return -1;
    }
}

/* Start a sampler of report rows (sampleReports; bins: count 0 for none), as
 * granularSampleCurrents. */
extern "C" __attribute__((visibility("default"))) int granularSampleReports(
        void* integrator, int interval, int capacity, int bins, double origin, double width,
        char* error, int errorSize) {
    try {
        GranularPlugin::BinGrid grid;
        grid.count = bins;
        grid.origin = origin;
        grid.width = width;
        return verletAt(integrator).sampleReports(interval, capacity, grid);
    }
    catch (const std::exception& e) {
        std::snprintf(error, errorSize, "%s", e.what());
        return -1;
    }
}

/* A sampler's rows (take): their number, or -1 with the reason in error. */
extern "C" __attribute__((visibility("default"))) int granularTake(
        void* integrator, int handle, int current, double* out, int capacity, char* error,
        int errorSize) {
    try {
        return verletAt(integrator).take(handle, current != 0, out, capacity);
    }
    catch (const std::exception& e) {
        std::snprintf(error, errorSize, "%s", e.what());
        return -1;
    }
}

/* Whether granularReadReport can run for this integrator: 0, or 1 with the reason. */
extern "C" __attribute__((visibility("default"))) int granularReportUnavailable(
        void* integrator, char* error, int errorSize) {
    auto* verlet = dynamic_cast<GranularPlugin::GranularVerletIntegrator*>(static_cast<Integrator*>(integrator));
    const std::string why = verlet == nullptr ? "not the plugin's GranularVerletIntegrator"
                                              : verlet->reportUnavailable();
    std::snprintf(error, errorSize, "%s", why.c_str());
    return why.empty() ? 0 : 1;
}
