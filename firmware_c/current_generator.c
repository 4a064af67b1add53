/**
 * @file current_generator.c
 * @brief Current generator (twin of firmware_py/current_generator.py); see current_generator.h.
 */
#include "current_generator.h"

#include "fixed_point.h"

int32_t current_gen_init_i32(current_gen_instance_i32 *inst, uint16_t num_velocity, uint16_t num_curves,
                             const int16_t *p_velocity_raw, const uint16_t *p_current_ma, const int32_t *p_force_mn,
                             uint16_t blend_velocity_raw)
{
    uint32_t j;
    uint32_t k;
    if (inst == NULL || p_velocity_raw == NULL || p_current_ma == NULL || p_force_mn == NULL) {
        return FW_E_NULL_POINTER;
    }
    if (num_velocity < CURRENT_GEN_MIN_POINTS || num_curves < CURRENT_GEN_MIN_POINTS) {
        return CURRENT_GEN_INIT_ERR_SIZE;
    }
    if (num_curves > CURRENT_GEN_MAX_CURVES) {
        return CURRENT_GEN_INIT_ERR_SIZE;
    }
    for (j = 1u; j < num_velocity; j++) {
        if (p_velocity_raw[j] <= p_velocity_raw[j - 1u]) {
            return CURRENT_GEN_INIT_ERR_ORDER;
        }
    }
    for (k = 0u; k < num_curves; k++) {
        if (k > 0u && p_current_ma[k] <= p_current_ma[k - 1u]) {
            return CURRENT_GEN_INIT_ERR_ORDER;
        }
        for (j = 0u; j < num_velocity; j++) {
            const int32_t f = p_force_mn[k * num_velocity + j];
            if (f < -CURRENT_GEN_FORCE_LIMIT_MN || f > CURRENT_GEN_FORCE_LIMIT_MN) {
                return CURRENT_GEN_INIT_ERR_RANGE;
            }
        }
    }
    if (blend_velocity_raw > CURRENT_GEN_BLEND_MAX_RAW) {
        return CURRENT_GEN_INIT_ERR_RANGE;
    }
    for (k = 0u; k < num_curves; k++) {
        const int32_t *row = &p_force_mn[k * num_velocity];
        for (j = 0u; j < num_velocity; j++) {
            const int32_t f = row[j];
            const int16_t v = p_velocity_raw[j];
            if ((v > 0 && f < 0) || (v < 0 && f > 0) || (v == 0 && f != 0)) {
                return CURRENT_GEN_INIT_ERR_MONOTONE; /* not dissipative */
            }
            if (j > 0u && f < row[j - 1u]) {
                return CURRENT_GEN_INIT_ERR_MONOTONE; /* falls with velocity */
            }
            if (k > 0u) {
                const int32_t below = p_force_mn[(k - 1u) * num_velocity + j];
                if ((v >= 0 && f < below) || (v <= 0 && f > below)) {
                    return CURRENT_GEN_INIT_ERR_MONOTONE; /* weaker than the curve of the lower current */
                }
            }
        }
    }
    inst->num_velocity = num_velocity;
    inst->num_curves = num_curves;
    inst->p_velocity_raw = p_velocity_raw;
    inst->p_current_ma = p_current_ma;
    inst->p_force_mn = p_force_mn;
    inst->blend_velocity_raw = blend_velocity_raw;
    return CURRENT_GEN_INIT_OK;
}

uint16_t current_gen_segment_i32(const current_gen_instance_i32 *inst, int32_t velocity_raw, int32_t *p_weight)
{
    const int16_t *grid = inst->p_velocity_raw;
    const uint32_t n = inst->num_velocity;
    uint32_t lo = 0u;
    uint32_t hi = n - 1u;
    int32_t dv;
    int32_t offset;
    if (velocity_raw <= grid[0]) {
        *p_weight = 0;
        return 0u;
    }
    if (velocity_raw >= grid[n - 1u]) {
        *p_weight = CURRENT_GEN_WEIGHT_ONE;
        return (uint16_t)(n - 2u);
    }
    while (hi - lo > 1u) {
        const uint32_t mid = (lo + hi) >> 1;
        if (grid[mid] <= velocity_raw) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    dv = (int32_t)grid[lo + 1u] - (int32_t)grid[lo];
    offset = velocity_raw - (int32_t)grid[lo];
    /* 0 <= offset < dv <= 65535: the shift and the sum stay below 2^31 */
    *p_weight = div_trunc((offset << CURRENT_GEN_WEIGHT_SHIFT) + (dv >> 1), dv);
    return (uint16_t)lo;
}

void current_gen_forces_i32(const current_gen_instance_i32 *inst, int32_t velocity_raw, int32_t *p_forces_mn)
{
    int32_t weight;
    const uint32_t j = current_gen_segment_i32(inst, velocity_raw, &weight);
    uint32_t k;
    for (k = 0u; k < inst->num_curves; k++) {
        const int32_t *row = &inst->p_force_mn[k * inst->num_velocity];
        const int32_t delta = row[j + 1u] - row[j];
        p_forces_mn[k] = row[j] + (int32_t)round_shift(mul_i32_i64(delta, weight), CURRENT_GEN_WEIGHT_SHIFT);
    }
}

uint16_t current_gen_eq35_i32(const current_gen_instance_i32 *inst, int32_t desired_force_mn, int32_t velocity_raw,
                              uint8_t *p_branch)
{
    int32_t forces[CURRENT_GEN_MAX_CURVES];
    const uint16_t *currents = inst->p_current_ma;
    const uint32_t nc = inst->num_curves;
    int32_t target = desired_force_mn;
    uint32_t k;
    if (desired_force_mn == 0 || velocity_raw == 0 || (desired_force_mn > 0) != (velocity_raw > 0)) {
        *p_branch = CURRENT_GEN_NON_DISSIPATIVE;
        return currents[0];
    }
    current_gen_forces_i32(inst, velocity_raw, forces);
    if (velocity_raw < 0) {
        target = neg_sat_int32(desired_force_mn);
        for (k = 0u; k < nc; k++) {
            forces[k] = -forces[k];
        }
    }
    if (target <= forces[0]) {
        *p_branch = CURRENT_GEN_BELOW_MIN;
        return currents[0];
    }
    for (k = 0u; k + 1u < nc; k++) {
        if (target <= forces[k + 1u]) {
            const int32_t span = forces[k + 1u] - forces[k];
            int32_t step_ma;
            int64_t numerator;
            *p_branch = CURRENT_GEN_OK;
            if (span <= 0) {
                return currents[k];
            }
            step_ma = (int32_t)currents[k + 1u] - (int32_t)currents[k];
            numerator = mul_i32_i64(target - forces[k], step_ma) + (span >> 1);
            return (uint16_t)(currents[k] + div_trunc_i64(numerator, span));
        }
    }
    *p_branch = CURRENT_GEN_ABOVE_MAX;
    return currents[nc - 1u];
}

uint16_t current_gen_bracket_i32(const current_gen_instance_i32 *inst, int32_t desired_force_mn, int32_t velocity_raw,
                                 int32_t *p_weight, uint8_t *p_curve, int32_t *p_force_lo_mn, int32_t *p_force_hi_mn)
{
    int32_t forces[CURRENT_GEN_MAX_CURVES];
    const uint16_t j = current_gen_segment_i32(inst, velocity_raw, p_weight);
    const uint32_t nc = inst->num_curves;
    uint32_t k = 0u;
    current_gen_forces_i32(inst, velocity_raw, forces);
    if (desired_force_mn != 0 && velocity_raw != 0 && (desired_force_mn > 0) == (velocity_raw > 0)) {
        if (velocity_raw < 0) {
            const int32_t magnitude = neg_sat_int32(desired_force_mn);
            while (k + 2u < nc && magnitude > -forces[k + 1u]) {
                k++;
            }
        } else {
            while (k + 2u < nc && desired_force_mn > forces[k + 1u]) {
                k++;
            }
        }
    }
    *p_curve = (uint8_t)k;
    *p_force_lo_mn = forces[k];
    *p_force_hi_mn = forces[k + 1u];
    return j;
}

uint16_t current_gen_blend_i32(const current_gen_instance_i32 *inst, uint16_t current_ma, int32_t velocity_raw,
                               uint8_t *p_blended)
{
    const uint32_t blend = inst->blend_velocity_raw;
    const uint32_t speed = velocity_raw < 0 ? 0u - (uint32_t)velocity_raw : (uint32_t)velocity_raw;
    if (speed >= blend) {
        *p_blended = 0u;
        return current_ma;
    }
    /* speed < blend <= 32767, so both operands and the product fit int32_t */
    *p_blended = 1u;
    return (uint16_t)div_trunc(mul_i32((int32_t)current_ma, (int32_t)speed) + (int32_t)(blend >> 1),
                               (int32_t)blend);
}

uint16_t current_gen_i32(const current_gen_instance_i32 *inst, int32_t desired_force_mn, int32_t velocity_raw,
                         uint8_t *p_status)
{
    uint8_t status;
    uint8_t blended;
    uint16_t current = current_gen_eq35_i32(inst, desired_force_mn, velocity_raw, &status);
    if (status == CURRENT_GEN_NON_DISSIPATIVE) {
        *p_status = status;
        return current;
    }
    current = current_gen_blend_i32(inst, current, velocity_raw, &blended);
    if (blended != 0u) {
        status = (uint8_t)(status | CURRENT_GEN_BLENDED);
    }
    *p_status = status;
    return current;
}
