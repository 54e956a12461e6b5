/* What this machine's core can do, measured (bench/methods/roofline.py):
 *
 * msk_peak_scalar: GFLOP/s of scalar double multiply and add in 8 independent chains, no
 *   fused multiply-add and no vectors (the kernels are compiled -ffp-contract=off, and
 *   CasADi's generated code is straight-line scalar code): the most such code can reach.
 * msk_peak_vector: the same arithmetic over an array in L1 that the compiler vectorises
 *   (built with -O3 -march=native): the core's peak without fused multiply-add.
 * msk_read_bandwidth: GB/s summing a large array (main memory).
 * Each returns the rate measured over about `seconds` of CPU time.
 */
#include <stdlib.h>
#include <time.h>

static double cpu_s(void) {
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

__attribute__((optimize("no-tree-vectorize", "no-tree-slp-vectorize")))
double msk_peak_scalar(double seconds, double* sink) {
    double a0 = 1, a1 = 2, a2 = 3, a3 = 4, a4 = 5, a5 = 6, a6 = 7, a7 = 8;
    const double m = 0.9999999, c = 1e-7;
    long iters = 0;
    double t0 = cpu_s(), t = t0;
    while (t - t0 < seconds) {
        for (int i = 0; i < 100000; i++) {
            a0 = a0 * m + c; a1 = a1 * m + c; a2 = a2 * m + c; a3 = a3 * m + c;
            a4 = a4 * m + c; a5 = a5 * m + c; a6 = a6 * m + c; a7 = a7 * m + c;
        }
        iters += 100000;
        t = cpu_s();
    }
    *sink = a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7;
    return 16.0 * iters / (t - t0) * 1e-9;
}

#define VN 1024
double msk_peak_vector(double seconds, double* sink) {
    static double a[VN];
    for (int i = 0; i < VN; i++) a[i] = 1.0 + i * 1e-3;
    const double m = 0.9999999, c = 1e-7;
    long iters = 0;
    double t0 = cpu_s(), t = t0;
    while (t - t0 < seconds) {
        for (int r = 0; r < 1000; r++)
            for (int i = 0; i < VN; i++) a[i] = a[i] * m + c;
        iters += 1000;
        t = cpu_s();
    }
    double s = 0;
    for (int i = 0; i < VN; i++) s += a[i];
    *sink = s;
    return 2.0 * VN * iters / (t - t0) * 1e-9;
}

double msk_read_bandwidth(double seconds, double* sink) {
    const long n = 1L << 24;  /* 128 MB */
    double* a = malloc(sizeof(double) * n);
    if (!a) return 0.0;
    for (long i = 0; i < n; i++) a[i] = (double)(i & 1023);
    long passes = 0;
    double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
    double t0 = cpu_s(), t = t0;
    while (t - t0 < seconds) {
        for (long i = 0; i < n; i += 4) { s0 += a[i]; s1 += a[i + 1]; s2 += a[i + 2]; s3 += a[i + 3]; }
        passes++;
        t = cpu_s();
    }
    *sink = s0 + s1 + s2 + s3;
    free(a);
    return 8.0 * n * passes / (t - t0) * 1e-9;
}
