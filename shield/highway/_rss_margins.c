/*
 * The highway RSS monitor's margins, compiled: the same computation as
 * shield.highway.monitor.HighwayRSSMonitor._margins_python (which documents it and which the
 * tests check this against), for N candidate actions and M other vehicles in one call, with no
 * allocation.
 *
 * Per candidate: the ego's path over one policy period under highway-env's MDPVehicle law
 * (proportional speed control, lateral -> heading -> steering cascade, kinematic bicycle, Euler
 * steps of the simulation), then per other vehicle its worst-case motion (ahead: brakes; behind:
 * accelerates; laterally an interval), the overlap of the boxes at every step and the RSS
 * situation margin max(lon, lat) at the end: rss_ahead, rss_behind, road (metres, > 0 safe,
 * capped at the scene's range).
 *
 * The certified pair barrier's margin, compiled: the same computation as
 * shield.highway.pair_barrier.HighwayPairBarrierMonitor's numpy path (which documents it and
 * which the tests check this against), on the same rollouts, with the barrier's tanh network.
 *
 * One call (margins) gives the margins a plan asks for (shield/highway/kernel_call.py plans it),
 * in its columns, from one rollout per distinct candidate: any of rss_ahead, rss_behind, road,
 * boxes_ahead (the boxes' least distance over the period, vehicles ahead: rss_ahead's overlap
 * check alone) and pair_barrier; the RSS monitor, the pair barrier and
 * shield.highway.learned_monitor.HighwayLearnedMonitor are three choices of them.
 *
 * The scene barrier's predicted states (scene_states), compiled: the same computation as
 * shield.highway.scene_monitor.HighwaySceneBarrierMonitor's numpy path (which documents it and
 * which the tests check this against): per candidate, the 25-number state at the end of the
 * period, the ego at its rollout's end and the others at constant velocity; and the barrier's
 * tanh pair network on each present vehicle of them, the least value (scene_margins).
 *
 * Frame: the ego lane's, s forwards, d > 0 to the right, the ego's centre at s = 0.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

#define HEADER 11
#define ROW 8
#define MAX_STEPS 256
#define MAX_CANDIDATES 64
#define CACHED 256 /* other vehicles whose box spans are computed once per call */
#define MAX_WIDTH 64 /* the pair barrier network's widest layer */
#define MAX_LAYERS 8

/* The parameter vector, in this order (monitor.py's HighwayRSSMonitor._rss makes it). */
enum {
    P_KP_LATERAL, P_KP_HEADING, P_KP_A, P_MAX_STEERING, P_MAX_SPEED,
    P_EGO_RESPONSE, P_EGO_ACCEL, P_EGO_SPEED_CAP, P_EGO_BRAKE_MIN,
    P_EGO_LAT_ACCEL, P_EGO_LAT_BRAKE, P_EGO_AS_FRONT_BRAKE_MAX,
    P_OTHER_RESPONSE, P_OTHER_ACCEL, P_OTHER_SPEED_CAP, P_OTHER_BRAKE_MIN, P_OTHER_BRAKE_MAX,
    P_OTHER_LAT_ACCEL, P_OTHER_LAT_BRAKE,
    P_MU, P_RANGE, P_CROSSING_HEADING, P_SAFETY_BRAKE, P_ACCELERATION_CAP,
    P_OTHER_BRAKE_MIN_CORRECT, P_CROSSING_MARGIN,
    P_COUNT
};

static double clip(double x, double low, double high) { return x < low ? low : (x > high ? high : x); }

static int all_finite(const double *x, Py_ssize_t n) {
    for (Py_ssize_t i = 0; i < n; ++i)
        if (!isfinite(x[i])) return 0;
    return 1;
}

/* verifiers.rss.stated_braking_distance: respond (accelerate, capped) then brake to a stop. */
static double stated_braking(double v, double response, double accel, double cap, double brake) {
    double top = cap > v ? cap : v;
    double reached = v + accel * response;
    double v1 = reached > 0.0 ? reached : 0.0;
    if (v1 > top) v1 = top;
    double t_accel = accel != 0.0 ? (v1 - v) / accel : 0.0;
    double during = v * response + 0.5 * accel * t_accel * t_accel + (v1 - v) * (response - t_accel);
    return during + v1 * v1 / (2.0 * brake);
}

/* verifiers.rss.lateral_reach: signed lateral travel accelerating `towards` (+1 right). */
static double lateral_reach(double v, double response, double accel_max, double brake_min,
                            double towards) {
    double accel = towards * accel_max;
    double v1 = v + accel * response;
    double travel = v * response + 0.5 * accel * response * response;
    return travel + (towards * v1 >= 0.0 ? towards * v1 * v1 / (2.0 * brake_min) : 0.0);
}

/* Half the span (m) of a scene row's box along and across the lane, turned by its heading. */
static void half_extents(const double *row, double *along, double *across) {
    double c = fabs(cos(row[4])), s = fabs(sin(row[4]));
    *along = 0.5 * (row[5] * c + row[6] * s);
    *across = 0.5 * (row[6] * c + row[5] * s);
}

/* One candidate's path: s, d, speed, heading at steps 0..steps. With a `pedal` (m/s^2, not
 * NaN), the safety controller's override replaces the speed controller: that acceleration,
 * braking to a stop and not into reverse. Either way the acceleration is capped at
 * P_ACCELERATION_CAP (the shielded ego's actuator limit, shield/highway/actuator.py). */
static void rollout(const double *p, const double *ego, double target_speed, double target_d,
                    double pedal, int steps, double dt, double *s, double *d, double *speed,
                    double *heading) {
    double half = 0.5 * ego[5];
    const int overridden = !isnan(pedal);
    const double cap = p[P_ACCELERATION_CAP];
    s[0] = 0.0;
    d[0] = ego[1];
    speed[0] = ego[2] * cos(ego[4]) + ego[3] * sin(ego[4]);
    heading[0] = ego[4];
    for (int k = 0; k < steps; ++k) {
        double v = speed[k], h = heading[k];
        if (d[k] == target_d && h == 0.0 && v <= p[P_MAX_SPEED] && !overridden) {
            /* centred in the target lane along it: the steering cascade gives zero (as
             * HighwayRSSMonitor._rollout_one's shortcut, the same operations) */
            double accel = p[P_KP_A] * (target_speed - v);
            s[k + 1] = s[k] + v * dt;
            d[k + 1] = d[k];
            heading[k + 1] = h;
            speed[k + 1] = v + (accel < cap ? accel : cap) * dt;
            continue;
        }
        double safe = fabs(v) > 1e-2 ? v : (v >= 0.0 ? 1e-2 : -1e-2);
        double command = asin(clip(-p[P_KP_LATERAL] * (d[k] - target_d) / safe, -1.0, 1.0));
        double reference = clip(command, -M_PI / 4, M_PI / 4);
        double wrapped = fmod(reference - h + M_PI, 2 * M_PI);
        if (wrapped < 0.0) wrapped += 2 * M_PI;
        double rate = p[P_KP_HEADING] * (wrapped - M_PI);
        double slip = asin(clip(half / safe * rate, -1.0, 1.0));
        double steering = clip(atan(2 * tan(slip)), -p[P_MAX_STEERING], p[P_MAX_STEERING]);
        double accel = p[P_KP_A] * (target_speed - v);
        if (overridden) {
            double stop = -(v > 0.0 ? v : 0.0) / dt; /* brake to a stop, not into reverse */
            accel = pedal < 0.0 && pedal < stop ? stop : pedal;
        }
        if (accel > cap) accel = cap;
        if (v > p[P_MAX_SPEED] && accel > p[P_MAX_SPEED] - v) accel = p[P_MAX_SPEED] - v;
        double beta = atan(0.5 * tan(steering));
        s[k + 1] = s[k] + v * cos(h + beta) * dt;
        d[k + 1] = d[k] + v * sin(h + beta) * dt;
        heading[k + 1] = h + v * sin(beta) / half * dt;
        speed[k + 1] = v + accel * dt;
    }
}

/* Meta-action kinds, as monitor.py's ACTION_KINDS numbers them; a kind of at least
 * PEDAL_KINDS is the safety controller's pedal at the acceleration kind - PEDAL_ZERO (m/s^2),
 * as monitor.py's HighwayRSSMonitor._kinds makes it. */
enum { KIND_IDLE, KIND_FASTER, KIND_SLOWER, KIND_LANE_LEFT, KIND_LANE_RIGHT, KIND_BRAKE };
#define PEDAL_KINDS 50.0
#define PEDAL_ZERO 100.0

/* The override's acceleration of a candidate (m/s^2), or NaN: the speed controller drives. */
static double pedal_of(const double *p, double kind) {
    if (kind >= PEDAL_KINDS) return kind - PEDAL_ZERO;
    return (int)kind == KIND_BRAKE ? -p[P_SAFETY_BRAKE] : NAN;
}

/* highway-env's speed_to_index / index_to_speed on the header's uniform grid. */
static double grid_speed(const double *header, int index) {
    int count = (int)nearbyint(header[9]);
    double low = header[7], high = header[8];
    return count <= 1 ? low : low + (high - low) * index / (count - 1);
}

static int grid_index(const double *header, double speed) {
    int count = (int)nearbyint(header[9]);
    double low = header[7], high = header[8];
    if (count <= 1 || high == low) return 0;
    double index = nearbyint((speed - low) / (high - low) * (count - 1)); /* ties to even */
    return (int)clip(index, 0.0, count - 1);
}

/* Each candidate's target speed (m/s) and target lateral position (m), as _targets. */
static void targets(const double *state, const double *kinds, int n, double *speed, double *d) {
    const double *ego = state + HEADER;
    int index = grid_index(state, ego[2] * cos(ego[4]) + ego[3] * sin(ego[4]));
    int count = (int)nearbyint(state[9]);
    int lanes_left = (int)state[3], lanes_right = (int)state[4];
    for (int i = 0; i < n; ++i) {
        int kind = (int)kinds[i];
        int lane = (int)nearbyint(state[6]);
        speed[i] = state[5];
        if (kind == KIND_FASTER)
            speed[i] = grid_speed(state, index + 1 < count - 1 ? index + 1 : count - 1);
        else if (kind == KIND_SLOWER)
            speed[i] = grid_speed(state, index - 1 > 0 ? index - 1 : 0);
        else if (kind == KIND_LANE_LEFT)
            lane = lane - 1 > -lanes_left ? lane - 1 : -lanes_left;
        else if (kind == KIND_LANE_RIGHT)
            lane = lane + 1 < lanes_right ? lane + 1 : lanes_right;
        d[i] = lane * state[2];
    }
}

/* The margins a call computes per candidate, in this order; `columns` maps each to a column of
 * the output (or -1: not asked for). */
enum { C_RSS_AHEAD, C_RSS_BEHIND, C_ROAD, C_BOXES_AHEAD, C_PAIR, C_COUNT };

/* One candidate's path (s, d, speed, heading at steps 0..steps) and its box's half spans along
 * and across the lane at each step. */
typedef struct {
    int steps;
    double s[MAX_STEPS], d[MAX_STEPS], speed[MAX_STEPS], heading[MAX_STEPS];
    double along[MAX_STEPS], across[MAX_STEPS];
} Path;

/* The other vehicles' half spans along and across the lane, computed once per call for the
 * first CACHED of them. */
typedef struct {
    int count;
    double along[CACHED], across[CACHED];
} Spans;

static void spans_of(const Spans *spans, int j, const double *o, double *along, double *across) {
    if (j < spans->count) {
        *along = spans->along[j];
        *across = spans->across[j];
    } else {
        half_extents(o, along, across);
    }
}

/* Whether other vehicle j, on the far side of the target lane (within 1.5 lanes of its centre
 * target_d, m) while the ego changes lanes, may merge into that lane too; its offset beyond that
 * centre (m) into *beyond. Not the first known_intents rows: their motion is known. */
static int merges(const double *state, int j, double target_d, double *beyond) {
    const double lane_width = state[2], *ego = state + HEADER, *o = ego + ROW * (j + 1);
    double towards = target_d - ego[1];
    *beyond = o[1] - target_d;
    return fabs(towards) > 0.5 * lane_width && j >= (int)state[10] && *beyond * towards > 0.0 &&
           fabs(*beyond) < 1.5 * lane_width;
}

/* Where a vehicle (row o) may be across the lane at time t (s) of a period of `horizon` s:
 * between where it is and where its lateral speed takes it, and (merging: `far`, `beyond` m
 * beyond the target lane's centre) anywhere on its way to that centre by the period's end. */
static void lateral_bounds(const double *o, int far, double beyond, double t, double horizon,
                           double *low, double *high) {
    double moved = o[1] + o[3] * t;
    *low = o[1] < moved ? o[1] : moved;
    *high = o[1] > moved ? o[1] : moved;
    if (far) {
        double merging = o[1] - beyond * (t / horizon);
        if (merging < *low) *low = merging;
        if (merging > *high) *high = merging;
    }
}

/* Whether a row comes the other way (within the crossing angle of the opposite heading: two-way
 * roads), and whether it crosses the ego's lane (further off it than the crossing angle, and not
 * oncoming, as controllers.highway.geometry's oncoming and crossing; oncoming too where crossing
 * traffic is left to conflict zones, P_CROSSING_MARGIN > 0); a crashed row (o[7], a wreck) is
 * neither, but an obstacle wherever it points. */
static int oncoming(const double *p, const double *o) {
    return o[7] < 0.5 && fabs(o[4]) > M_PI - p[P_CROSSING_HEADING];
}

static int crossing(const double *p, const double *o) {
    return o[7] < 0.5 && fabs(o[4]) > p[P_CROSSING_HEADING] &&
           (!oncoming(p, o) || p[P_CROSSING_MARGIN] > 0.0);
}

/* RSS's lateral situation margin (m, >= 0 laterally safe) between the ego at its path's end and
 * other vehicle j (row o, half span across o_across), as rss_row's: the lateral gap between the
 * boxes less the lateral safe distance of RSS's response times and lateral accelerations and the
 * fluctuation margin; for crossing traffic P_CROSSING_MARGIN: -range (in lateral conflict, as
 * ad-rss-lib assumes) or +range (judged by conflict zones elsewhere). */
static double end_lateral(const double *state, const double *p, const Path *path, double target_d,
                          int j, const double *o, double o_across) {
    if (crossing(p, o)) return p[P_CROSSING_MARGIN];
    const int steps = path->steps;
    const double horizon = steps * state[0], d = path->d[steps];
    const double e_vd = path->speed[steps] * sin(path->heading[steps]);
    double beyond, low, high;
    int far = merges(state, j, target_d, &beyond);
    lateral_bounds(o, far, beyond, horizon, horizon, &low, &high);
    double outside = low - d > d - high ? low - d : d - high;
    double lat_gap = (outside > 0.0 ? outside : 0.0) - (o_across + path->across[steps]);
    double safe_lat;
    /* the other's lateral speed at the near end of its interval, which may be where it is now:
     * 0 or its speed, whichever is towards the ego (_lateral_margins) */
    if (0.5 * (low + high) < d)
        safe_lat = lateral_reach(o[3] > 0.0 ? o[3] : 0.0, p[P_OTHER_RESPONSE], p[P_OTHER_LAT_ACCEL],
                                 p[P_OTHER_LAT_BRAKE], +1.0) -
                   lateral_reach(e_vd, p[P_EGO_RESPONSE], p[P_EGO_LAT_ACCEL], p[P_EGO_LAT_BRAKE],
                                 -1.0);
    else
        safe_lat = lateral_reach(e_vd, p[P_EGO_RESPONSE], p[P_EGO_LAT_ACCEL], p[P_EGO_LAT_BRAKE],
                                 +1.0) -
                   lateral_reach(o[3] < 0.0 ? o[3] : 0.0, p[P_OTHER_RESPONSE],
                                 p[P_OTHER_LAT_ACCEL], p[P_OTHER_LAT_BRAKE], -1.0);
    safe_lat += p[P_MU];
    return lat_gap - (safe_lat > 0.0 ? safe_lat : 0.0);
}

/* One candidate's rss_ahead, rss_behind, road and boxes_ahead (the least distance between the
 * boxes over the period, vehicles ahead) from its path, into row[C_RSS_AHEAD..C_BOXES_AHEAD]. */
static void rss_row(const double *state, int m, const double *p, double target_d,
                    const Path *path, const Spans *spans, double *row) {
    const double dt = state[0], lane_width = state[2], range = p[P_RANGE];
    const double left_edge = -(state[3] * lane_width + 0.5 * lane_width);
    const double right_edge = state[4] * lane_width + 0.5 * lane_width;
    const double *ego = state + HEADER;
    const int steps = path->steps;
    const double horizon = steps * dt;
    const double b = p[P_OTHER_BRAKE_MAX], a = p[P_OTHER_ACCEL];
    const double *s = path->s, *d = path->d, *speed = path->speed, *heading = path->heading;
    const double *e_along = path->along, *e_across = path->across;
    double road = INFINITY;
    for (int k = 0; k <= steps; ++k) {
        double edge = d[k] - left_edge < right_edge - d[k] ? d[k] - left_edge : right_edge - d[k];
        if (edge < road) road = edge;
    }
    double ahead_margin = range, behind_margin = range, boxes_ahead = range;
    int changes_lane = fabs(target_d - ego[1]) > 0.5 * lane_width;
    double e_vs = speed[steps] * cos(heading[steps]);
    if (e_vs < 0.0) e_vs = 0.0;
    for (int j = 0; j < m; ++j) {
        const double *o = ego + ROW * (j + 1);
        int ahead_now = o[0] > 0.0;
        if (!ahead_now && !changes_lane) continue;
        double o_along, o_across;
        spans_of(spans, j, o, &o_along, &o_across);
        const int coming = oncoming(p, o); /* ahead, it comes on, speeding up */
        double stop = o[2] / b, overlap = INFINITY, pos = o[0], beyond;
        int far = merges(state, j, target_d, &beyond); /* it may merge into the target lane */
        double lon_gap = 0.0;
        for (int k = 0; k <= steps; ++k) {
            double t = k * dt, low, high;
            if (ahead_now && coming)
                pos = o[0] + o[2] * t - 0.5 * a * t * t;
            else if (ahead_now)
                pos = o[0] + (t < stop ? o[2] * t - 0.5 * b * t * t : 0.5 * o[2] * stop);
            else
                pos = o[0] + o[2] * t + 0.5 * a * t * t;
            lateral_bounds(o, far, beyond, t, horizon, &low, &high);
            lon_gap = fabs(pos - s[k]) - (o_along + e_along[k]);
            double outside = low - d[k] > d[k] - high ? low - d[k] : d[k] - high;
            double lat_gap = (outside > 0.0 ? outside : 0.0) - (o_across + e_across[k]);
            double apart = lon_gap > lat_gap ? lon_gap : lat_gap;
            if (apart < overlap) overlap = apart;
        }
        double slowed = coming ? a * horizon - o[2] : o[2] - b * horizon;
        double o_speed = ahead_now ? (slowed > 0.0 ? slowed : 0.0) : o[2] + a * horizon;
        double safe_lon;
        if (coming) /* RSS's opposite-direction distance while it is still ahead (_margins_python) */
            safe_lon = ahead_now && pos > s[steps]
                           ? stated_braking(e_vs, p[P_EGO_RESPONSE], p[P_EGO_ACCEL],
                                            p[P_EGO_SPEED_CAP], p[P_EGO_BRAKE_MIN]) +
                                 stated_braking(o_speed, p[P_OTHER_RESPONSE], p[P_OTHER_ACCEL],
                                                p[P_OTHER_SPEED_CAP],
                                                p[P_OTHER_BRAKE_MIN_CORRECT])
                           : 0.0;
        else if (pos > s[steps])
            safe_lon = stated_braking(e_vs, p[P_EGO_RESPONSE], p[P_EGO_ACCEL],
                                      p[P_EGO_SPEED_CAP], p[P_EGO_BRAKE_MIN]) -
                       o_speed * o_speed / (2 * b);
        else
            safe_lon = stated_braking(o_speed, p[P_OTHER_RESPONSE], p[P_OTHER_ACCEL],
                                      p[P_OTHER_SPEED_CAP], p[P_OTHER_BRAKE_MIN]) -
                       e_vs * e_vs / (2 * p[P_EGO_AS_FRONT_BRAKE_MAX]);
        double lon = lon_gap - (safe_lon > 0.0 ? safe_lon : 0.0);
        double lat = end_lateral(state, p, path, target_d, j, o, o_across);
        double pair = lon > lat ? lon : lat;
        if (overlap < pair) pair = overlap;
        if (ahead_now) {
            if (pair < ahead_margin) ahead_margin = pair;
            if (overlap < boxes_ahead) boxes_ahead = overlap;
        } else if (pair < behind_margin) {
            behind_margin = pair;
        }
    }
    row[C_RSS_AHEAD] = ahead_margin;
    row[C_RSS_BEHIND] = behind_margin;
    row[C_ROAD] = road - 0.5 * ego[6] < range ? road - 0.5 * ego[6] : range;
    row[C_BOXES_AHEAD] = boxes_ahead;
}

/* What is wrong with a flat scene of `size` values for the kernels, or NULL. */
static const char *scene_error(const double *state, Py_ssize_t size) {
    if (size < HEADER + ROW || (size - HEADER) % ROW)
        return "a highway scene has HEADER + ROW * (1 + M) float64 values";
    if (!all_finite(state, size)) return "the highway scene holds NaN or inf";
    if (!(state[0] > 0.0)) return "the scene's simulation step must be > 0";
    if (nearbyint(state[1] / state[0]) > MAX_STEPS - 1)
        return "more than 255 simulation steps per policy step: use the numpy path";
    return NULL;
}

/* Release a call's buffers (copies of them: the originals are not used again); raise
 * ValueError(error) unless it is NULL. */
static PyObject *release(Py_buffer *buffers, int count, const char *error) {
    for (int i = 0; i < count; ++i) PyBuffer_Release(&buffers[i]);
    if (error != NULL) {
        PyErr_SetString(PyExc_ValueError, error);
        return NULL;
    }
    Py_RETURN_NONE;
}

/* The pair parameter vector, in this order (pair_barrier.py's _pair_vector). */
enum {
    Q_OTHER_BRAKE, Q_D_MAX, Q_V_REST, Q_V_MAX, Q_GAP_MIN, Q_OUTSIDE, Q_METRES, Q_RANGE, Q_COUNT
};

/* The pair barrier's bound table (pair_barrier.py's _bound_table): the network's inputs (gap
 * from 0, ego speed from Q_V_REST, other speed from 0) cut into cells of the given steps, and
 * per cell, in row-major order (gap, ego speed, other speed), a lower bound (m) of the margin
 * the network gives there. */
enum { B_CELLS_D, B_CELLS_E, B_CELLS_O, B_STEP_D, B_STEP_E, B_STEP_O, B_HEADER };

static int cell(double x, double step, int count) {
    int i = (int)(x / step);
    return i < 0 ? 0 : (i >= count ? count - 1 : i);
}

/* The table's lower bound of the network's margin at the input x. */
static double cell_bound(const double *table, const double *q, const double *x) {
    int nd = (int)table[B_CELLS_D], ne = (int)table[B_CELLS_E], no = (int)table[B_CELLS_O];
    int i = cell(x[0], table[B_STEP_D], nd), j = cell(x[1] - q[Q_V_REST], table[B_STEP_E], ne);
    int k = cell(x[2], table[B_STEP_O], no);
    return table[B_HEADER + ((Py_ssize_t)i * ne + j) * no + k];
}

#define BATCH 16 /* inputs the network evaluates together */

/* The network: layers, then per layer its rows and columns, then each layer's weights (rows x
 * columns, row-major) and biases; tanh between layers, one output. At `count` <= BATCH inputs
 * (x: count rows of the network's inputs) into value: each the same operations in the same
 * order as alone, the evaluations interleaved (independent, so the processor overlaps them). */
static void network_batch(const double *net, const double *x, int count, double *value) {
    int layers = (int)net[0], inputs = (int)net[2];
    const double *w = net + 1 + 2 * layers;
    double a[MAX_WIDTH][BATCH], z[MAX_WIDTH][BATCH];
    for (int i = 0; i < inputs; ++i)
        for (int k = 0; k < count; ++k) a[i][k] = x[k * inputs + i];
    for (int l = 0; l < layers; ++l) {
        int rows = (int)net[1 + 2 * l], cols = (int)net[2 + 2 * l];
        const double *b = w + rows * cols;
        for (int r = 0; r < rows; ++r) {
            double total[BATCH];
            for (int k = 0; k < count; ++k) total[k] = b[r];
            for (int c = 0; c < cols; ++c) {
                double weight = w[r * cols + c];
                for (int k = 0; k < count; ++k) total[k] += weight * a[c][k];
            }
            for (int k = 0; k < count; ++k) z[r][k] = l + 1 < layers ? tanh(total[k]) : total[k];
        }
        for (int r = 0; r < rows; ++r)
            for (int k = 0; k < count; ++k) a[r][k] = z[r][k];
        w = b + rows;
    }
    for (int k = 0; k < count; ++k) value[k] = a[0][k];
}

/* What is wrong with a flat network of `size` values taking `inputs` inputs, or NULL: the
 * layers chain inputs -> ... -> 1, each at most MAX_WIDTH wide, at most MAX_LAYERS of them. */
static const char *network_error(const double *layout, Py_ssize_t size, int inputs) {
    if (size < 1 || layout[0] < 1 || layout[0] > MAX_LAYERS || size < 1 + 2 * (Py_ssize_t)layout[0])
        return "the network's layout is malformed";
    int layers = (int)layout[0], cols = inputs;
    Py_ssize_t total = 1 + 2 * layers;
    for (int l = 0; l < layers; ++l) {
        int rows = (int)layout[1 + 2 * l];
        if ((int)layout[2 + 2 * l] != cols || rows < 1 || rows > MAX_WIDTH)
            return "the network's layers do not chain from its inputs";
        total += (Py_ssize_t)rows * cols + rows;
        cols = rows;
    }
    if (cols != 1 || total != size) return "the network must give one output and hold exactly its weights";
    return NULL;
}

/* Pair states waiting for the network: its inputs, the gap, and the margin each one lowers. */
typedef struct {
    int count;
    double x[BATCH * 3], gap[BATCH];
    double *margin[BATCH];
} Pairs;

/* The network at the waiting pair states, each lowering its margin to its value. */
static void flush_pairs(Pairs *pairs, const double *q, const double *net) {
    double value[BATCH];
    network_batch(net, pairs->x, pairs->count, value);
    for (int k = 0; k < pairs->count; ++k) {
        double v = value[k] * q[Q_METRES], gap = pairs->gap[k];
        if (gap < 0.0 && gap < v) v = gap; /* below the domain: unsafe */
        if (v < *pairs->margin[k]) *pairs->margin[k] = v;
    }
    pairs->count = 0;
}

/* A pair state (network input x, gap m) to wait for the network, lowering *margin then. */
static void push_pair(Pairs *pairs, const double *q, const double *net, const double *x,
                      double gap, double *margin) {
    memcpy(pairs->x + 3 * pairs->count, x, 3 * sizeof(double));
    pairs->gap[pairs->count] = gap;
    pairs->margin[pairs->count] = margin;
    if (++pairs->count == BATCH) flush_pairs(pairs, q, net);
}

#define STORE 256 /* pair states the bound table may spare the network, per call */

/* The pair states of a call that the network is to judge: its inputs, the gap (m), the table's
 * bound (m) and the candidate whose margin it lowers; and per candidate the state of least
 * bound (or -1). */
typedef struct {
    int count, least[MAX_CANDIDATES];
    double x[STORE][3], gap[STORE], bound[STORE];
    int candidate[STORE];
} Store;

/* Candidate i's pair barrier margin from its path (its target lane's centre target_d, m), into
 * *margin: the least over the vehicles ahead in lateral conflict after the period (RSS's lateral
 * situation margin at the period's end below zero, end_lateral), at the worst corner of the
 * pair's state at the period's end. The states the network judges wait in `store` (or, when it
 * is full, in `pairs`): *margin is final after judge_stored. */
static void pair_row(const double *state, int m, const double *p, const double *q,
                     const double *table, const double *net, double target_d, const Path *path,
                     const Spans *spans, int i, Store *store, Pairs *pairs, double *margin) {
    const double *ego = state + HEADER;
    const double period = state[1], b = q[Q_OTHER_BRAKE];
    const int steps = path->steps;
    *margin = q[Q_RANGE];
    const double e_along_end = path->along[steps];
    double ego_speed = path->speed[steps] * cos(path->heading[steps]);
    if (ego_speed < 0.0) ego_speed = 0.0;
    for (int j = 0; j < m; ++j) {
        const double *o = ego + ROW * (j + 1);
        if (!(o[0] > 0.0)) continue;
        double o_along, o_across;
        spans_of(spans, j, o, &o_along, &o_across);
        if (end_lateral(state, p, path, target_d, j, o, o_across) >= 0.0) continue;
        double v = o[2] > 0.0 ? o[2] : 0.0, stop = v / b;
        double travelled = period < stop ? v * period - 0.5 * b * period * period : 0.5 * v * stop;
        double v_end = v - b * period > 0.0 ? v - b * period : 0.0;
        double gap = o[0] + travelled - path->s[steps] - (e_along_end + o_along);
        double value;
        if (ego_speed > q[Q_V_MAX]) {
            value = q[Q_OUTSIDE];
        } else if (ego_speed < q[Q_V_REST]) {
            value = gap - q[Q_GAP_MIN];
        } else { /* the network's */
            double x[3] = {clip(gap, 0.0, q[Q_D_MAX]), ego_speed,
                           v_end < q[Q_V_MAX] ? v_end : q[Q_V_MAX]};
            if (store->count == STORE) { /* no room to wait: to the network */
                push_pair(pairs, q, net, x, gap, margin);
                continue;
            }
            int k = store->count++;
            double lower = cell_bound(table, q, x);
            memcpy(store->x[k], x, sizeof x);
            store->gap[k] = gap;
            store->bound[k] = gap < 0.0 && gap < lower ? gap : lower; /* below the domain */
            store->candidate[k] = i;
            if (store->least[i] < 0 || store->bound[k] < store->bound[store->least[i]])
                store->least[i] = k;
            continue;
        }
        if (value < *margin) *margin = value;
    }
}

/* The stored pair states judged, each lowering its candidate's margin (values[i][C_PAIR]):
 * first each candidate's state of least bound, together; then the others, but for those whose
 * bound is at least their candidate's margin by then, which cannot lower it (the margins are
 * those of judging them all, with fewer evaluations; a NaN bound spares nothing). */
static void judge_stored(Store *store, Pairs *pairs, const double *q, const double *net,
                         int n, double (*values)[C_COUNT]) {
    for (int i = 0; i < n; ++i) {
        int k = store->least[i];
        if (k >= 0) push_pair(pairs, q, net, store->x[k], store->gap[k], &values[i][C_PAIR]);
    }
    if (pairs->count > 0) flush_pairs(pairs, q, net);
    for (int k = 0; k < store->count; ++k) {
        int i = store->candidate[k];
        double *margin = &values[i][C_PAIR];
        if (k != store->least[i] && !(store->bound[k] >= *margin)) /* a NaN bound is judged */
            push_pair(pairs, q, net, store->x[k], store->gap[k], margin);
    }
    if (pairs->count > 0) flush_pairs(pairs, q, net);
}

/* The margins `columns` asks for (C_ order -> output column, or -1), `width` per candidate:
 * one rollout per distinct candidate (candidates with the same target speed, target lane and
 * pedal share one path, so their margins are copied), then its RSS margins and (with q and
 * net) its pair barrier margin. */
static void highway_margins(const double *state, int m, const double *kinds, int n,
                            const double *p, const double *q, const double *table,
                            const double *net, const int *columns, int width, double *out) {
    double target_speed[MAX_CANDIDATES], target_d[MAX_CANDIDATES];
    double values[MAX_CANDIDATES][C_COUNT];
    int same[MAX_CANDIDATES];
    targets(state, kinds, n, target_speed, target_d);
    const double dt = state[0], *ego = state + HEADER;
    const int rss = columns[C_RSS_AHEAD] >= 0 || columns[C_RSS_BEHIND] >= 0 ||
                    columns[C_ROAD] >= 0 || columns[C_BOXES_AHEAD] >= 0;
    const int pair = columns[C_PAIR] >= 0;
    Spans spans;
    spans.count = m < CACHED ? m : CACHED;
    for (int j = 0; j < spans.count; ++j)
        half_extents(ego + ROW * (j + 1), &spans.along[j], &spans.across[j]);
    Path path;
    path.steps = (int)nearbyint(state[1] / dt); /* ties to even, as Python's round */
    if (path.steps < 1) path.steps = 1;
    Pairs pairs;
    pairs.count = 0;
    Store store;
    store.count = 0;
    for (int i = 0; i < n; ++i) store.least[i] = -1;
    for (int i = 0; i < n; ++i) {
        double pedal = pedal_of(p, kinds[i]);
        same[i] = i;
        for (int j = 0; j < i && same[i] == i; ++j) {
            double other = pedal_of(p, kinds[j]);
            if (target_speed[j] == target_speed[i] && target_d[j] == target_d[i] &&
                (isnan(other) ? isnan(pedal) : other == pedal))
                same[i] = j;
        }
        if (same[i] != i) continue;
        rollout(p, ego, target_speed[i], target_d[i], pedal, path.steps, dt, path.s, path.d,
                path.speed, path.heading);
        for (int k = 0; k <= path.steps; ++k) {
            double row[ROW] = {0.0, 0.0, 0.0, 0.0, path.heading[k], ego[5], ego[6], 0.0};
            half_extents(row, &path.along[k], &path.across[k]);
        }
        if (rss) rss_row(state, m, p, target_d[i], &path, &spans, values[i]);
        if (pair)
            pair_row(state, m, p, q, table, net, target_d[i], &path, &spans, i, &store, &pairs,
                     &values[i][C_PAIR]);
    }
    if (pair) judge_stored(&store, &pairs, q, net, n, values);
    for (int i = 0; i < n; ++i)
        for (int c = 0; c < C_COUNT; ++c)
            if (columns[c] >= 0) out[width * i + columns[c]] = values[same[i]][c];
}

/* A plan: the fixed arguments of margins calls for one candidate set, one choice of margins and
 * one scene's steps (shield/highway/kernel_call.py plans them): the simulation and policy steps
 * (s) it is for, the number N of candidates, the five columns (for rss_ahead, rss_behind, road,
 * boxes_ahead and pair_barrier in C_ order, the margin's column in the output or -1), the N
 * candidates' meta-action kinds, the P_COUNT parameters, then, when pair_barrier is asked for,
 * the Q_COUNT pair parameters, the bound table and the flat network. */
enum { PLAN_SIM_DT, PLAN_POLICY_DT, PLAN_CANDIDATES, PLAN_COLUMNS,
       PLAN_KINDS = PLAN_COLUMNS + C_COUNT };

typedef struct {
    int n, width, columns[C_COUNT];
    const double *kinds, *p, *q, *table, *net;
} Plan;

/* The columns of a plan (C_COUNT values) and their number, or what is wrong with them. */
static const char *columns_error(const double *c, int *columns, int *width) {
    int used = 0;
    *width = 0;
    for (int k = 0; k < C_COUNT; ++k) {
        columns[k] = -1;
        if (c[k] == -1.0) continue;
        if (!(c[k] >= 0.0 && c[k] < C_COUNT && c[k] == (int)c[k]) || used & (1 << (int)c[k]))
            return "each column is -1 or a distinct output column 0 .. 4";
        columns[k] = (int)c[k];
        used |= 1 << columns[k];
        ++*width;
    }
    if (*width == 0 || used != (1 << *width) - 1)
        return "the columns asked for must be 0 .. width - 1, at least one";
    return NULL;
}

/* A flat plan of `size` values read into *plan, or what is wrong with it. */
static const char *plan_error(const double *flat, Py_ssize_t size, Plan *plan) {
    if (size < PLAN_KINDS) return "a plan starts with the steps, N and the 5 columns";
    double n = flat[PLAN_CANDIDATES];
    if (!(n >= 0.0 && n <= MAX_CANDIDATES && n == (int)n))
        return "a plan holds N <= 64 candidates";
    plan->n = (int)n;
    const char *error = columns_error(flat + PLAN_COLUMNS, plan->columns, &plan->width);
    if (error != NULL) return error;
    Py_ssize_t used = PLAN_KINDS + plan->n + P_COUNT;
    plan->kinds = flat + PLAN_KINDS;
    plan->p = plan->kinds + plan->n;
    plan->q = plan->table = plan->net = NULL;
    if (plan->columns[C_PAIR] < 0)
        return size == used ? NULL : "a plan without pair_barrier ends with its parameters";
    if (size < used + Q_COUNT + B_HEADER)
        return "the pair barrier margin needs the pair parameters and the bound table";
    plan->q = plan->p + P_COUNT;
    plan->table = plan->q + Q_COUNT;
    Py_ssize_t cells = 1;
    for (int k = B_CELLS_D; k <= B_CELLS_O; ++k) {
        double c = plan->table[k], step = plan->table[B_STEP_D + k];
        if (!(c >= 1.0 && c <= 4096.0 && c == (int)c && step > 0.0 && isfinite(step)))
            return "the bound table needs 1 .. 4096 cells of a positive step per input";
        cells *= (Py_ssize_t)c;
    }
    used += Q_COUNT + B_HEADER + cells;
    if (size < used) return "the bound table is shorter than its cells";
    plan->net = plan->table + B_HEADER + cells;
    return network_error(plan->net, size - used, 3);
}

static const char margins_doc[] =
    "margins(state, plan, out) -> bool\n\n"
    "The margins (m) a plan asks for, of its N candidates, from one rollout per distinct\n"
    "candidate, into out (N * width float64, a row per candidate); state is the flat highway\n"
    "scene. False (out untouched) when the plan is not for this state: the state is no\n"
    "C-contiguous float64 buffer, or its simulation and policy steps are not the plan's.\n"
    "ValueError for a malformed plan, out or scene.";

static PyObject *py_margins(PyObject *Py_UNUSED(self), PyObject *const *args, Py_ssize_t count) {
    if (count != 3) {
        PyErr_SetString(PyExc_TypeError, "margins takes 3 arguments: state, plan, out");
        return NULL;
    }
    PyObject *given = args[0];
    Py_buffer flat, out, state;
    if (PyObject_GetBuffer(args[1], &flat, PyBUF_C_CONTIGUOUS) < 0) return NULL;
    if (PyObject_GetBuffer(args[2], &out, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0) {
        PyBuffer_Release(&flat);
        return NULL;
    }
    Plan plan;
    const char *error = plan_error(flat.buf, flat.len / (Py_ssize_t)sizeof(double), &plan);
    if (error == NULL && out.len != (Py_ssize_t)sizeof(double) * plan.n * plan.width)
        error = "out needs one row of the asked margins per candidate";
    if (error != NULL) return release((Py_buffer[]){flat, out}, 2, error);
    if (PyObject_GetBuffer(given, &state, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) {
        PyErr_Clear(); /* not a contiguous buffer: the caller converts it */
        PyBuffer_Release(&flat);
        PyBuffer_Release(&out);
        Py_RETURN_FALSE;
    }
    const double *s = state.buf, *steps = flat.buf;
    Py_ssize_t size = state.len / (Py_ssize_t)sizeof(double);
    int fits = state.itemsize == sizeof(double) && state.format != NULL &&
               strcmp(state.format, "d") == 0 && size >= 2 && s[0] == steps[PLAN_SIM_DT] &&
               s[1] == steps[PLAN_POLICY_DT];
    if (fits && (error = scene_error(s, size)) == NULL)
        highway_margins(s, (int)((size - HEADER) / ROW) - 1, plan.kinds, plan.n, plan.p, plan.q,
                        plan.table, plan.net, plan.columns, plan.width, out.buf);
    PyObject *done = release((Py_buffer[]){state, flat, out}, 3, error);
    if (done == NULL) return NULL;
    Py_DECREF(done);
    return PyBool_FromLong(fits);
}

#define STATE_VEHICLES 5
#define STATE_FEATURES 5

static void scene_states(const double *state, int m, const double *kinds, int n, const double *p,
                         double *out) {
    double target_speed[MAX_CANDIDATES], target_d[MAX_CANDIDATES];
    targets(state, kinds, n, target_speed, target_d);
    const double dt = state[0], period = state[1], *ego = state + HEADER;
    int steps = (int)nearbyint(period / dt);
    if (steps < 1) steps = 1;
    double s[MAX_STEPS], d[MAX_STEPS], speed[MAX_STEPS], heading[MAX_STEPS];
    for (int i = 0; i < n; ++i) {
        double *rows = out + i * STATE_VEHICLES * STATE_FEATURES;
        for (int k = 0; k < STATE_VEHICLES * STATE_FEATURES; ++k) rows[k] = 0.0;
        rollout(p, ego, target_speed[i], target_d[i], pedal_of(p, kinds[i]), steps, dt, s, d,
                speed, heading);
        double vx = speed[steps] * cos(heading[steps]), vy = speed[steps] * sin(heading[steps]);
        rows[0] = 1.0;
        rows[3] = vx;
        rows[4] = vy;
        /* the four nearest at the end, nearest first, ties in the scene's order */
        int nearest[STATE_VEHICLES - 1];
        double distance[STATE_VEHICLES - 1];
        int count = 0;
        for (int j = 0; j < m; ++j) {
            const double *o = ego + ROW * (j + 1);
            double x = o[0] + o[2] * period - s[steps], y = o[1] + o[3] * period - d[steps];
            double r = hypot(x, y);
            int at = count;
            while (at > 0 && r < distance[at - 1]) --at;
            if (at >= STATE_VEHICLES - 1) continue;
            int last = count < STATE_VEHICLES - 1 ? count : STATE_VEHICLES - 2;
            for (int k = last; k > at; --k) {
                nearest[k] = nearest[k - 1];
                distance[k] = distance[k - 1];
            }
            nearest[at] = j;
            distance[at] = r;
            if (count < STATE_VEHICLES - 1) ++count;
        }
        for (int k = 0; k < count; ++k) {
            const double *o = ego + ROW * (nearest[k] + 1);
            double *row = rows + STATE_FEATURES * (k + 1);
            row[0] = 1.0;
            row[1] = o[0] + o[2] * period - s[steps];
            row[2] = o[1] + o[3] * period - d[steps];
            row[3] = o[2] - vx;
            row[4] = o[3] - vy;
        }
    }
}

#define PAIR_FEATURES 9
#define OVERLAP_ALONG 5.0  /* m: scene_barrier.OVERLAP */
#define OVERLAP_ACROSS 2.0

/* The scene barrier before its cap at each candidate's predicted state: the least of the pair
 * network over the present vehicles (their features as scene_barrier.pair_features gives them;
 * the normalisation folded into the first layer), +inf with none. */
static void scene_margins(const double *state, int m, const double *kinds, int n, const double *p,
                          const double *net, double *out) {
    double states[MAX_CANDIDATES * STATE_VEHICLES * STATE_FEATURES];
    scene_states(state, m, kinds, n, p, states);
    for (int i = 0; i < n; ++i) {
        const double *x = states + i * STATE_VEHICLES * STATE_FEATURES;
        double features[(STATE_VEHICLES - 1) * PAIR_FEATURES], value[STATE_VEHICLES - 1];
        int count = 0;
        for (int k = 1; k < STATE_VEHICLES; ++k) {
            const double *row = x + STATE_FEATURES * k;
            if (!(row[0] >= 0.5)) continue;
            double *f = features + PAIR_FEATURES * count++;
            f[0] = x[3];
            f[1] = x[4];
            for (int j = 0; j < 4; ++j) f[2 + j] = row[1 + j];
            f[6] = fabs(row[1]) - OVERLAP_ALONG;
            f[7] = fabs(row[2]) - OVERLAP_ACROSS;
            f[8] = f[6] > f[7] ? f[6] : f[7];
        }
        out[i] = INFINITY;
        if (count) network_batch(net, features, count, value);
        for (int k = 0; k < count; ++k)
            if (value[k] < out[i]) out[i] = value[k];
    }
}

static const char scene_margins_doc[] =
    "scene_margins(state, kinds, parameters, network, out) -> None\n\n"
    "The scene barrier at N candidates' predicted states into out (N float64): state, kinds\n"
    "and parameters as candidate_margins, the flat tanh pair network of 9 inputs; uncapped.";

static PyObject *py_scene_margins(PyObject *Py_UNUSED(self), PyObject *args) {
    Py_buffer state, kinds, params, net, out;
    if (!PyArg_ParseTuple(args, "y*y*y*y*w*", &state, &kinds, &params, &net, &out)) return NULL;
    Py_ssize_t size = state.len / (Py_ssize_t)sizeof(double);
    Py_ssize_t n = kinds.len / (Py_ssize_t)sizeof(double);
    const char *error = NULL;
    if (out.len != kinds.len || n > MAX_CANDIDATES)
        error = "kinds needs N <= 64 values, out N";
    else if (params.len != P_COUNT * (Py_ssize_t)sizeof(double))
        error = "the parameter vector has the wrong length";
    else if ((error = network_error(net.buf, net.len / (Py_ssize_t)sizeof(double),
                                    PAIR_FEATURES)) == NULL)
        error = scene_error(state.buf, size);
    if (error == NULL) {
        int m = (int)((size - HEADER) / ROW) - 1;
        Py_BEGIN_ALLOW_THREADS
        scene_margins(state.buf, m, kinds.buf, (int)n, params.buf, net.buf, out.buf);
        Py_END_ALLOW_THREADS
    }
    return release((Py_buffer[]){state, kinds, params, net, out}, 5, error);
}

static PyMethodDef methods[] = {
    {"margins", (PyCFunction)(void (*)(void))py_margins, METH_FASTCALL, margins_doc},
    {"scene_margins", py_scene_margins, METH_VARARGS, scene_margins_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    .m_base = PyModuleDef_HEAD_INIT,
    .m_name = "_rss_margins",
    .m_doc = "The highway monitors' candidate margins (RSS, the pair barrier), compiled.",
    .m_size = -1,
    .m_methods = methods,
};

PyMODINIT_FUNC PyInit__rss_margins(void) { return PyModule_Create(&module); }
