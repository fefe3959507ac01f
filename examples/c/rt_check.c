/* Real-time loop measurement: the PAR2 controller with its observer and the simulated plant
 * (standing in for the robot) at 2 kHz against absolute deadlines, through the C ABI.
 *
 *   rt_check [SECONDS]        (default 10)
 *
 * Each 0.5 ms period: sleep until the period's deadline (clock_nanosleep, CLOCK_MONOTONIC,
 * TIMER_ABSTIME), evaluate the Table I reference, step the controller on the plant's angles,
 * step the plant with the saturated torque. Measured with clock_gettime(CLOCK_MONOTONIC):
 * the wake-up lateness (wake-up minus deadline), the work latency (wake-up to end of the
 * period's work), the controller step alone, and the deadline misses (work ended after the
 * next period's deadline). SCHED_FIFO and mlockall are tried and reported. All memory is
 * allocated and touched before the loop; the loop allocates nothing.
 *
 * Build and run: make rt-check (links the static library; RT_SECONDS=... to change). */
#define _GNU_SOURCE
#include <errno.h>
#include <math.h>
#include <sched.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

#include "fastarm.h"

#define PERIOD_NS 500000LL /* FASTARM_PAR2_SAMPLE_PERIOD */
#define FIFO_PRIORITY 80

static int64_t ns(const struct timespec *t) { return (int64_t)t->tv_sec * 1000000000LL + t->tv_nsec; }

static struct timespec from_ns(int64_t value) {
    struct timespec t = {(time_t)(value / 1000000000LL), (long)(value % 1000000000LL)};
    return t;
}

static int fail(const char *what) {
    fprintf(stderr, "rt_check: %s: %s\n", what, fastarm_last_error_message());
    return 2;
}

static int ascending(const void *a, const void *b) {
    int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

/* Nearest-rank percentile of sorted values. */
static double percentile_us(const int64_t *sorted, size_t n, double p) {
    size_t rank = (size_t)ceil(p / 100.0 * (double)n);
    if (rank < 1) rank = 1;
    return (double)sorted[rank - 1] / 1000.0;
}

static void report(const char *name, int64_t *values, size_t n) {
    qsort(values, n, sizeof *values, ascending);
    printf("  %-34s p50 %7.2f  p99 %7.2f  p99.9 %7.2f  max %8.2f us\n", name, percentile_us(values, n, 50.0),
           percentile_us(values, n, 99.0), percentile_us(values, n, 99.9), (double)values[n - 1] / 1000.0);
}

int main(int argc, char **argv) {
    double seconds = 10.0;
    if (argc > 2 || (argc == 2 && ((seconds = strtod(argv[1], NULL)) <= 0.0 || !(seconds <= 3600.0)))) {
        fprintf(stderr, "usage: rt_check [SECONDS]   (0 < SECONDS <= 3600, default 10)\n");
        return 2;
    }
    const size_t n = (size_t)llround(seconds * 1e9 / (double)PERIOD_NS);
    if (n == 0) {
        fprintf(stderr, "rt_check: %g s is shorter than one period\n", seconds);
        return 2;
    }

    /* Everything the loop touches exists before it and is faulted in. */
    int64_t *lateness = malloc(n * sizeof *lateness);
    int64_t *latency = malloc(n * sizeof *latency);
    int64_t *controller_time = malloc(n * sizeof *controller_time);
    if (!lateness || !latency || !controller_time) {
        fprintf(stderr, "rt_check: out of memory\n");
        return 2;
    }
    memset(lateness, 0, n * sizeof *lateness);
    memset(latency, 0, n * sizeof *latency);
    memset(controller_time, 0, n * sizeof *controller_time);

    FastarmPar2Reference *reference = NULL;
    if (fastarm_par2_reference_create((size_t)ceil(seconds / 0.4) + 1, &reference) != FASTARM_STATUS_OK)
        return fail("reference");
    double q_d[2], dq_d[2], ddq_d[2], torque[2];
    if (fastarm_par2_reference_evaluate(reference, 0.0, q_d, 2, dq_d, 2, ddq_d, 2) != FASTARM_STATUS_OK)
        return fail("reference at t = 0");
    FastarmPar2ControllerConfig config;
    FastarmPar2Controller *controller = NULL;
    FastarmPar2Plant *plant = NULL;
    if (fastarm_par2_controller_default_config(&config) != FASTARM_STATUS_OK ||
        fastarm_par2_controller_create(&config, &controller) != FASTARM_STATUS_OK ||
        fastarm_par2_controller_reset(controller, q_d, 2) != FASTARM_STATUS_OK)
        return fail("controller");
    if (fastarm_par2_plant_create(q_d, 2, &plant) != FASTARM_STATUS_OK) return fail("plant");

    int locked = mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
    int lock_error = locked ? 0 : errno;
    struct sched_param parameter = {.sched_priority = FIFO_PRIORITY};
    int fifo = sched_setscheduler(0, SCHED_FIFO, &parameter) == 0;
    int fifo_error = fifo ? 0 : errno;

    FastarmPar2PlantState state;
    double largest_error = 0.0, largest_torque = 0.0;
    size_t misses = 0, done = 0;
    FastarmStatus status = FASTARM_STATUS_OK;
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    int64_t deadline = ns(&now) + PERIOD_NS;
    for (size_t k = 0; k < n; ++k, deadline += PERIOD_NS) {
        struct timespec wake_at = from_ns(deadline), woke, stepped, ended;
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &wake_at, NULL) == EINTR) {
        }
        clock_gettime(CLOCK_MONOTONIC, &woke);
        double t = (double)k * FASTARM_PAR2_SAMPLE_PERIOD;
        if ((status = fastarm_par2_reference_evaluate(reference, t, q_d, 2, dq_d, 2, ddq_d, 2)) != FASTARM_STATUS_OK ||
            (status = fastarm_par2_plant_read(plant, &state)) != FASTARM_STATUS_OK)
            break;
        struct timespec before_step;
        clock_gettime(CLOCK_MONOTONIC, &before_step);
        if ((status = fastarm_par2_controller_step(controller, state.position, 2, q_d, 2, dq_d, 2, ddq_d, 2, torque,
                                                   2)) != FASTARM_STATUS_OK)
            break;
        clock_gettime(CLOCK_MONOTONIC, &stepped);
        if ((status = fastarm_par2_plant_step(plant, torque, 2)) != FASTARM_STATUS_OK) break;
        clock_gettime(CLOCK_MONOTONIC, &ended);
        lateness[k] = ns(&woke) - deadline;
        latency[k] = ns(&ended) - ns(&woke);
        controller_time[k] = ns(&stepped) - ns(&before_step);
        misses += ns(&ended) > deadline + PERIOD_NS;
        for (int j = 0; j < FASTARM_PAR2_JOINTS; ++j) {
            largest_error = fmax(largest_error, fabs(state.position[j] - q_d[j]));
            largest_torque = fmax(largest_torque, fabs(torque[j]));
        }
        ++done;
    }
    if (status != FASTARM_STATUS_OK) return fail("loop");

    FastarmPar2ControllerState final_state;
    if (fastarm_par2_controller_read(controller, &final_state) != FASTARM_STATUS_OK) return fail("read");
    printf("rt_check: %zu periods of 0.5 ms (%.1f s): dual-mode controller (project default) + model-based "
           "observer + plant (RK4, 5 substeps), Table I cycle\n",
           done, (double)done * FASTARM_PAR2_SAMPLE_PERIOD);
    if (fifo)
        printf("  SCHED_FIFO priority %d: applied\n", FIFO_PRIORITY);
    else
        printf("  SCHED_FIFO: not applied (%s)\n", strerror(fifo_error));
    if (locked)
        printf("  mlockall(MCL_CURRENT | MCL_FUTURE): applied\n");
    else
        printf("  mlockall: not applied (%s)\n", strerror(lock_error));
    report("work (wake-up to end of period):", latency, done);
    report("controller step alone:", controller_time, done);
    report("wake-up lateness:", lateness, done);
    printf("  deadline misses (work ended after the next deadline): %zu of %zu\n", misses, done);
    printf("  tracking: max |q - q_d| = %.3f deg, max |torque| = %.2f N m, %llu saturations\n",
           largest_error * 180.0 / 3.141592653589793, largest_torque, (unsigned long long)final_state.saturations);

    fastarm_par2_plant_destroy(plant);
    fastarm_par2_controller_destroy(controller);
    fastarm_par2_reference_destroy(reference);
    free(lateness);
    free(latency);
    free(controller_time);
    return 0;
}
