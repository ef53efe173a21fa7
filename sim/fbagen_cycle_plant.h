// fbagen co-simulation harnesses: the truth plant advanced one clock cycle at a time.
//
// For the top-level harness (hdl_templates/verilator_top.cpp.j2): the continuous
// plant x' = A x + B (F - U_eff), x = [X, X'], discretised exactly for one clock
// period h = 1 / clock_hz (computed in Python with scipy, fbagen/cosim/verilator_top.py):
//
//   x <- x + (dphi x - gam U_eff + psi0 F(cycle start) + psi1 F(cycle end))
//
// with dphi = expm(A h) - I (kept apart from I for precision), gam = int_0^h e^{As} B ds,
// and psi0/psi1 the first-order-hold weights of F over one cycle (F is linear within
// the cycle). Sample k's period starts at the k-th CNV rising edge (cycle cnv_k);
// within it F goes linearly from f0[k] to f1[k] over `period` cycles:
// F(cnv_k + j) = f0 (1 - j/period) + f1 j/period. The ADC samples X at the start of
// the CNV-rising cycle, adds noise[k] and quantises it (fbagen::adc_code, as
// fbagen.fixed.loop.adc_code). Before the first CNV edge the plant is at rest with
// F = 0. A DAC update in cycle c reaches the plant at the start of cycle
// c + analog_cycles (U_eff = code * dac_lsb from then on).
//
// Input file "FBAGENC1" (little-endian): int64 nx, period, analog_cycles, samples,
// adc_bits; double adc_lsb, dac_lsb; double dphi[nx*nx] (row-major), gam[nx],
// psi0[nx], psi1[nx]; double f0[samples], f1[samples], noise[samples].
//
// An environment of the top-level harness (CyclePlant, CycleReplay) has:
//   int64_t samples() const;
//   int64_t sample(int64_t k, int64_t cycle);        // ADC code at CNV rising in `cycle`
//   void settle(int64_t k, int64_t cycle, int64_t code);  // DAC update in `cycle`
//   void advance(int64_t cycle);                     // integrate over `cycle`
//   double x(int64_t k) const;                       // X at sample k (NaN: no plant)
#ifndef FBAGEN_CYCLE_PLANT_H
#define FBAGEN_CYCLE_PLANT_H

#include <cfenv>
#include <cmath>
#include <cstdint>
#include <deque>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "fbagen_io.h"
#include "fbagen_plant.h"   // fbagen::adc_code

namespace fbagen {

class CyclePlant {
  public:
    explicit CyclePlant(const char* path) {
        BinReader in(path, "FBAGENC1");
        m_nx = in.i64();
        m_period = in.i64();
        m_analog = in.i64();
        m_samples = in.i64();
        m_adc_bits = static_cast<int>(in.i64());
        if (m_nx < 1 || m_nx > 64 || m_period < 1 || m_analog < 0 || m_samples < 0 ||
            m_adc_bits < 2 || m_adc_bits > 62)
            throw std::runtime_error(std::string(path) + ": bad cycle-plant header");
        m_adc_lsb = in.f64();
        m_dac_lsb = in.f64();
        m_dphi = in.f64s(m_nx * m_nx);
        m_gam = in.f64s(m_nx);
        m_psi0 = in.f64s(m_nx);
        m_psi1 = in.f64s(m_nx);
        m_f0 = in.f64s(m_samples);
        m_f1 = in.f64s(m_samples);
        m_noise = in.f64s(m_samples);
        in.expect_end();
        m_x.assign(static_cast<size_t>(m_nx), 0.0);
        m_d.assign(static_cast<size_t>(m_nx), 0.0);
        m_xs.assign(static_cast<size_t>(m_samples), std::numeric_limits<double>::quiet_NaN());
        std::fesetround(FE_TONEAREST);
    }

    int64_t samples() const { return m_samples; }
    int64_t analog_cycles() const { return m_analog; }
    double x(int64_t k) const { return m_xs[static_cast<size_t>(k)]; }

    // The CNV rising edge of sample k in `cycle`: X now (the start of the cycle).
    int64_t sample(int64_t k, int64_t cycle) {
        m_k = k;
        m_cnv = cycle;
        if (k >= m_samples) return 0;
        m_xs[static_cast<size_t>(k)] = m_x[0];
        return adc_code(m_x[0] + m_noise[static_cast<size_t>(k)], m_adc_lsb, m_adc_bits);
    }

    // Sample k's DAC update (LDAC falling edge) in `cycle`.
    void settle(int64_t, int64_t cycle, int64_t code) {
        m_pending.push_back({cycle + m_analog, static_cast<double>(code) * m_dac_lsb});
    }

    // Integrate over `cycle` (from its start to the start of the next one).
    inline void advance(int64_t cycle) {
        while (!m_pending.empty() && m_pending.front().cycle <= cycle) {
            m_u = m_pending.front().u;
            m_pending.pop_front();
        }
        // At rest before the first CNV edge; past the last sample nothing is observed.
        if (m_k < 0 || m_k >= m_samples) return;
        const size_t k = static_cast<size_t>(m_k);
        const int64_t j = cycle - m_cnv;
        double fs, fe;
        if (j < m_period) {
            // F at this cycle's start is the last cycle's F at its end when this cycle
            // follows it in the same sample: the same expression of the same j, so the
            // same double (it is not computed twice).
            if (m_fk == m_k && m_fj + 1 == j) {
                fs = m_fe;
            } else {
                const double t0 = static_cast<double>(j) / static_cast<double>(m_period);
                fs = m_f0[k] * (1.0 - t0) + m_f1[k] * t0;
            }
            const double t1 = static_cast<double>(j + 1) / static_cast<double>(m_period);
            fe = m_f0[k] * (1.0 - t1) + m_f1[k] * t1;
            m_fk = m_k;
            m_fj = j;
            m_fe = fe;
        } else {                           // a late CNV edge: F holds its end value
            fs = fe = m_f1[k];
            m_fk = -1;
        }
        // The same operations in the same order for every nx; the small ones unrolled.
        switch (m_nx) {
            case 2: integrate<2>(fs, fe); break;
            case 3: integrate<3>(fs, fe); break;
            case 4: integrate<4>(fs, fe); break;
            default: integrate<0>(fs, fe); break;
        }
    }

  private:
    // x <- x + (dphi x - gam U_eff + psi0 fs + psi1 fe); N = nx, or 0: m_nx at run time.
    template <int N> inline void integrate(double fs, double fe) {
        const size_t nx = N > 0 ? static_cast<size_t>(N) : static_cast<size_t>(m_nx);
        const double* dphi = m_dphi.data();
        double* x = m_x.data();
        double* d = m_d.data();
        for (size_t i = 0; i < nx; ++i) {
            double s = 0.0;
            for (size_t c = 0; c < nx; ++c) s += dphi[i * nx + c] * x[c];
            d[i] = s - m_gam[i] * m_u + m_psi0[i] * fs + m_psi1[i] * fe;
        }
        for (size_t i = 0; i < nx; ++i) x[i] += d[i];
    }

    struct Pending {
        int64_t cycle;
        double u;
    };
    int64_t m_nx = 0, m_period = 0, m_analog = 0, m_samples = 0;
    int m_adc_bits = 0;
    double m_adc_lsb = 0, m_dac_lsb = 0;
    std::vector<double> m_dphi, m_gam, m_psi0, m_psi1, m_f0, m_f1, m_noise, m_x, m_d, m_xs;
    std::deque<Pending> m_pending;
    double m_u = 0.0;
    int64_t m_k = -1, m_cnv = 0;
    int64_t m_fk = -1, m_fj = 0;   // the sample and cycle of m_fe, F at the last cycle's end
    double m_fe = 0.0;
};

// Open loop: ADC codes from a "FBAGENR1" file (as fbagen::ReplayCodes); no plant.
class CycleReplay {
  public:
    explicit CycleReplay(const char* path) : m_codes(path) {}
    int64_t samples() const { return m_codes.samples(); }
    int64_t sample(int64_t k, int64_t) const { return k < samples() ? m_codes.sample(k) : 0; }
    void settle(int64_t, int64_t, int64_t) {}
    void advance(int64_t) {}
    double x(int64_t) const { return std::numeric_limits<double>::quiet_NaN(); }

  private:
    ReplayCodes m_codes;
};

}  // namespace fbagen

#endif  // FBAGEN_CYCLE_PLANT_H
