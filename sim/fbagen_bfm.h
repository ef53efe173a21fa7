// fbagen co-simulation harnesses: bus-functional models of the converters and the UART.
//
// Line-by-line C++ ports of fbagen/cosim/bfm.py (Ad4003Model, Ad5791Model,
// UartRxModel, decode_telemetry), with the same checks and the same error
// texts: a violation throws fbagen::ProtocolError whose what() is exactly the
// message the Python model raises (the harness prints it and exits with
// kExitProtocol; fbagen/cosim/verilator_top.py raises
// fbagen.cosim.bfm.ProtocolError with it).
//
// Each model is stepped once per clock cycle with the values the DUT drives on
// its pins in that cycle (registered pins). An edge "in cycle c" means the pin
// differs from its value in cycle c - 1. A datasheet time t ns needs
// cycles(t, clock_hz) = ceil(t * clock_hz / 1e9) cycles; those counts are
// computed in Python (fbagen.hdl.parts.cycles, whose rounding is Python's) and
// given to the models with the ns value as a Limit. Measured times in messages
// are n * 1e9 / clock_hz printed with %g, as Python's f"{x:g}".
#ifndef FBAGEN_BFM_H
#define FBAGEN_BFM_H

#include <cstdint>
#include <cstdio>
#include <functional>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace fbagen {

// Exit codes of a top-level harness (fbagen/cosim/verilator_top.py maps them).
constexpr int kExitProtocol = 3;   // ProtocolError: stderr's last line is the message
constexpr int kExitTimeout = 4;    // RuntimeError: the samples were not through in time
constexpr int kExitValue = 5;      // ValueError (a code out of range)

class ProtocolError : public std::runtime_error {
  public:
    explicit ProtocolError(const std::string& msg) : std::runtime_error(msg) {}
};

class ValueError : public std::runtime_error {
  public:
    explicit ValueError(const std::string& msg) : std::runtime_error(msg) {}
};

// Python's f"{x:g}".
inline std::string fmt_g(double x) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%g", x);
    return buf;
}

// A datasheet time: the ns value and the cycles it needs at the clock.
struct Limit {
    double ns;
    int64_t cycles;
};

constexpr int64_t kNone = std::numeric_limits<int64_t>::min();   // Python's None

// Shared by the converter models: the clock and the ns/cycle conversions (bfm._Timed).
class Timed {
  public:
    Timed(std::string name, double clock_hz) : m_name(std::move(name)), m_clock_hz(clock_hz) {
        if (!(clock_hz > 0)) throw ValueError("clock_hz must be a positive number");
    }
    int64_t cycle = 0;   // the cycle the next step() describes

  protected:
    // Raise unless got_cycles cover the limit; "{}" in what is the measured time.
    inline void need(const char* symbol, const char* what, int64_t got_cycles,
                     const Limit& t) const {
        if (got_cycles < t.cycles) fail(symbol, what, got_cycles, t);
    }
    [[noreturn]] void fail(const char* symbol, const char* what, int64_t got_cycles,
                           const Limit& t) const {
        const std::string got = fmt_g(static_cast<double>(got_cycles) * 1e9 / m_clock_hz) + " ns";
        std::string w(what);
        const auto at = w.find("{}");
        if (at != std::string::npos) w.replace(at, 2, got);
        throw ProtocolError(m_name + " " + symbol + " violated: " + w + ", needs >= " +
                            fmt_g(t.ns) + " ns");
    }
    std::string m_name;
    double m_clock_hz;
};

// ---------------------------------------------------------------- AD4003

struct Ad4003Part {
    std::string name;
    int bits;
    Limit t_conv, t_cyc, t_cnvh, t_sck, t_sckl, t_sckh, t_dsdo, t_en, t_quiet2;
};

// The AD4003 in 3-wire CS mode without busy indicator (bfm.Ad4003Model).
// sample(cycle) gives the code converted at the CNV rising edge in that cycle.
class Ad4003Model : public Timed {
  public:
    using Sample = std::function<int64_t(int64_t)>;

    Ad4003Model(const Ad4003Part& part, double clock_hz, Sample sample)
        : Timed(part.name, clock_hz), m_p(part), m_sample(std::move(sample)) {}

    int64_t conversions = 0;          // len(conversions)
    std::vector<int64_t> reads;       // SCK pulses of each finished read

    // One cycle with the pins cnv, sck; returns sdo for this cycle.
    inline int step(int cnv, int sck) {
        const int64_t c = cycle;
        cnv = cnv ? 1 : 0;
        sck = sck ? 1 : 0;
        if (cnv && !m_pcnv) cnv_rise(c);
        if (m_pcnv && !cnv) cnv_fall(c);
        if (sck != m_psck) sck_edge(c, sck != 0);
        m_pcnv = cnv;
        m_psck = sck;
        ++cycle;
        if (!(m_reading && m_index < m_p.bits)) return 0;
        const int b = bit(m_index);
        return c >= m_valid_from ? b : 1 - b;
    }

  private:
    int bit(int64_t index) const {
        return static_cast<int>((m_code >> (m_p.bits - 1 - index)) & 1);
    }

    void cnv_rise(int64_t c) {
        if (m_rise != kNone) {
            need("tCYC", "CNV rising edge {} after the previous one", c - m_rise, m_p.t_cyc);
            if (m_sck_fall != kNone && m_sck_fall > m_rise)
                need("tQUIET2", "CNV rising edge {} after the last SCK falling edge",
                     c - m_sck_fall, m_p.t_quiet2);
            end_read();
        }
        const int64_t code = m_sample(c);
        const int64_t lo = -(int64_t(1) << (m_p.bits - 1)), hi = (int64_t(1) << (m_p.bits - 1)) - 1;
        if (!(lo <= code && code <= hi))
            throw ValueError("sample(" + std::to_string(c) + ") must be an integer in [" +
                             std::to_string(lo) + ", " + std::to_string(hi) + "], not " +
                             std::to_string(code));
        m_rise = c;
        m_fall = kNone;
        m_code = static_cast<uint64_t>(code) & ((uint64_t(1) << m_p.bits) - 1);
        ++conversions;
    }

    void end_read() {
        if (m_pulses != m_p.bits)
            throw ProtocolError(m_name + " frame violated: " + std::to_string(m_pulses) +
                                " SCK pulses read the conversion of cycle " +
                                std::to_string(m_rise) + ", needs " + std::to_string(m_p.bits));
        reads.push_back(m_pulses);
    }

    void cnv_fall(int64_t c) {
        need("tCNVH", "CNV high for {}", c - m_rise, m_p.t_cnvh);
        need("tCONV", "CNV falling edge {} after the CNV rising edge", c - m_rise, m_p.t_conv);
        m_fall = c;
        m_reading = true;
        m_pulses = 0;
        m_index = 0;
        m_valid_from = c + m_p.t_en.cycles;
    }

    void sck_edge(int64_t c, bool rising) {
        if (m_rise == kNone) return;          // no conversion yet: SDO is high impedance
        if (m_fall == kNone) {                // CNV still high: the conversion runs
            need("tCONV", "SCK edge {} after the CNV rising edge", c - m_rise, m_p.t_conv);
            return;
        }
        if (rising) {
            sck_rising(c);
        } else {
            if (m_sck_rise != kNone) need("tSCKH", "SCK high for {}", c - m_sck_rise, m_p.t_sckh);
            m_sck_fall = c;
            ++m_index;
            m_valid_from = c + m_p.t_dsdo.cycles;
        }
    }

    void sck_rising(int64_t c) {
        if (m_pulses == 0) {
            need("tEN", "first SCK rising edge {} after the CNV falling edge", c - m_fall,
                 m_p.t_en);
        } else {
            need("tSCKL", "SCK low for {}", c - m_sck_fall, m_p.t_sckl);
            need("tDSDO", "SCK rising edge (SDO capture) {} after the SCK falling edge",
                 c - m_sck_fall, m_p.t_dsdo);
            need("tSCK", "SCK period of {}", c - m_sck_rise, m_p.t_sck);
        }
        ++m_pulses;
        if (m_pulses > m_p.bits)
            throw ProtocolError(m_name + " frame violated: SCK pulse " + std::to_string(m_pulses) +
                                " in the read of the conversion of cycle " +
                                std::to_string(m_rise) + ", needs " + std::to_string(m_p.bits));
        m_sck_rise = c;
    }

    Ad4003Part m_p;
    Sample m_sample;
    int m_pcnv = 0, m_psck = 0;
    int64_t m_rise = kNone, m_fall = kNone;   // CNV edges of the current conversion
    uint64_t m_code = 0;
    bool m_reading = false;
    int64_t m_pulses = 0;                     // SCK rising edges of this read
    int64_t m_index = 0;                      // bit on SDO (SCK falling edges so far)
    int64_t m_valid_from = 0;
    int64_t m_sck_rise = kNone, m_sck_fall = kNone;
};

// ---------------------------------------------------------------- AD5791

struct Ad5791Part {
    std::string name;
    int bits;
    int frame_bits;
    Limit t1, t2, t3, t4, t5, t6, t8, t9, t10, t11;
};

// Control-register bits and register addresses (fbagen.hdl.parts).
constexpr uint32_t kRbuf = 1u << 1, kOpgnd = 1u << 2, kDactri = 1u << 3, kBin2sc = 1u << 4;
constexpr uint32_t kPowerOnControl = kRbuf | kOpgnd | kDactri;
enum : int { kRegNop = 0, kRegDac = 1, kRegControl = 2, kRegClearcode = 3, kRegSoftware = 4 };

struct DacUpdate {
    int64_t cycle;   // of the LDAC falling edge (or SYNC rising, CLR)
    int64_t code;    // signed output code
};

// The AD5791 write path (bfm.Ad5791Model).
class Ad5791Model : public Timed {
  public:
    Ad5791Model(const Ad5791Part& part, double clock_hz) : Timed(part.name, clock_hz), m_p(part) {
        power_on();
    }

    std::vector<DacUpdate> updates;
    int64_t frames = 0;     // len(frames)
    uint32_t control = 0, dac_register = 0, clearcode = 0;

    bool clamped() const { return (control & (kOpgnd | kDactri)) != 0; }
    int64_t output() const { return clamped() ? 0 : code(m_dac); }

    // One cycle with the pin values the DUT drives in it.
    inline void step(int sync_n, int sclk, int sdin, int ldac_n, int clr_n, int reset_n) {
        const int64_t c = cycle;
        sync_n = sync_n ? 1 : 0; sclk = sclk ? 1 : 0; sdin = sdin ? 1 : 0;
        ldac_n = ldac_n ? 1 : 0; clr_n = clr_n ? 1 : 0; reset_n = reset_n ? 1 : 0;
        const int psync = m_psync, psclk = m_psclk, psdin = m_psdin, pldac = m_pldac,
                  pclr = m_pclr;
        m_psync = sync_n; m_psclk = sclk; m_psdin = sdin; m_pldac = ldac_n; m_pclr = clr_n;
        ++cycle;
        if (!reset_n) {
            power_on();
            m_in_frame = false;
            return;
        }
        if (sdin != psdin) sdin_changed(c);
        if (psync && !sync_n) sync_falling(c);
        if (psclk && !sclk && m_in_frame) sclk_falling(c, psdin);
        if (sclk && !psclk) sclk_rising(c);
        if (sync_n && !psync && m_in_frame) sync_rising(c, ldac_n);
        if (pldac && !ldac_n) ldac_falling(c);
        if (ldac_n && !pldac && m_ldac_fall != kNone)
            need("t10", "LDAC low for {}", c - m_ldac_fall, m_p.t10);
        if (pclr && !clr_n) {
            m_dac = clearcode;
            record(c);
        }
    }

  private:
    void power_on() {
        control = kPowerOnControl;
        dac_register = 0x80000;   // written value (two's complement: VREFN)
        clearcode = 0;
        m_dac = 0x80000;          // the value the output shows when not clamped
    }

    // A 20-bit register value as a signed code.
    int64_t code(uint32_t raw) const {
        if (control & kBin2sc) return static_cast<int64_t>(raw) - (int64_t(1) << (m_p.bits - 1));
        return (raw >> (m_p.bits - 1)) & 1 ? static_cast<int64_t>(raw) - (int64_t(1) << m_p.bits)
                                           : static_cast<int64_t>(raw);
    }

    void sdin_changed(int64_t c) {
        if (m_sclk_fall != kNone && m_falls && c - m_sclk_fall < m_p.t9.cycles)
            need("t9", "SDIN changed {} after the SCLK falling edge", c - m_sclk_fall, m_p.t9);
        m_sdin_change = c;
    }

    void sync_falling(int64_t c) {
        if (m_sync_rise != kNone)
            need("t6", "SYNC high for {} between frames", c - m_sync_rise, m_p.t6);
        m_in_frame = true;
        m_falls = 0;
        m_word = 0;
        m_sync_fall = c;
    }

    void sclk_falling(int64_t c, int bit) {
        if (m_falls == 0)
            need("t4", "first SCLK falling edge {} after the SYNC falling edge", c - m_sync_fall,
                 m_p.t4);
        else
            need("t1", "SCLK cycle of {}", c - m_sclk_fall, m_p.t1);
        if (m_sclk_rise != kNone) need("t2", "SCLK high for {}", c - m_sclk_rise, m_p.t2);
        need("t8", "SDIN stable {} before the SCLK falling edge", c - m_sdin_change, m_p.t8);
        ++m_falls;
        if (m_falls > m_p.frame_bits)
            throw ProtocolError(m_name + " frame violated: SCLK falling edge " +
                                std::to_string(m_falls) + " while SYNC was low, needs " +
                                std::to_string(m_p.frame_bits));
        m_word = (m_word << 1) | static_cast<uint64_t>(bit);
        m_sclk_fall = c;
    }

    void sclk_rising(int64_t c) {
        if (m_sclk_fall != kNone && m_falls) need("t3", "SCLK low for {}", c - m_sclk_fall, m_p.t3);
        m_sclk_rise = c;
    }

    void sync_rising(int64_t c, int ldac_n) {
        if (m_falls)
            need("t5", "SYNC rising edge {} after the last SCLK falling edge", c - m_sclk_fall,
                 m_p.t5);
        if (m_falls != m_p.frame_bits)
            throw ProtocolError(m_name + " frame violated: " + std::to_string(m_falls) +
                                " SCLK falling edges while SYNC was low, needs " +
                                std::to_string(m_p.frame_bits));
        m_in_frame = false;
        m_sync_rise = c;
        m_falls = 0;
        ++frames;
        execute(c, m_word, !ldac_n);
    }

    void execute(int64_t c, uint64_t word, bool ldac_low) {
        if (word >> 23) return;               // a read: nothing changes on the write path
        const int reg = static_cast<int>((word >> 20) & 0x7);
        const uint32_t data = static_cast<uint32_t>(word & 0xFFFFF);
        if (reg == kRegDac) {
            if (clamped())
                throw ProtocolError(m_name + " control violated: DAC register written in cycle " +
                                    std::to_string(c) + " while OPGND/DACTRI clamp the output; "
                                    "write the control register first");
            dac_register = data;
            if (ldac_low) load(c);
        } else if (reg == kRegControl) {
            control = data & 0x3FE;
        } else if (reg == kRegClearcode) {
            clearcode = data;
        } else if (reg == kRegSoftware) {
            if (data & 4) {
                power_on();
            } else if (data & 2) {
                m_dac = clearcode;
                record(c);
            } else if (data & 1) {
                load(c);
            }
        }
    }

    void ldac_falling(int64_t c) {
        if (m_in_frame)
            throw ProtocolError(m_name + " t11 violated: LDAC falling edge in cycle " +
                                std::to_string(c) + " while SYNC is low, needs >= " +
                                fmt_g(m_p.t11.ns) + " ns after the SYNC rising edge");
        if (m_sync_rise != kNone)
            need("t11", "LDAC falling edge {} after the SYNC rising edge", c - m_sync_rise,
                 m_p.t11);
        m_ldac_fall = c;
        if (clamped())
            throw ProtocolError(m_name + " control violated: LDAC falling edge in cycle " +
                                std::to_string(c) + " while OPGND/DACTRI clamp the output");
        load(c);
    }

    void load(int64_t c) {
        m_dac = dac_register;
        record(c);
    }

    void record(int64_t c) { updates.push_back({c, code(m_dac)}); }

    Ad5791Part m_p;
    int m_psync = 1, m_psclk = 1, m_psdin = 0, m_pldac = 1, m_pclr = 1;
    int64_t m_sync_rise = kNone, m_sync_fall = kNone;
    bool m_in_frame = false;
    int64_t m_falls = 0;
    uint64_t m_word = 0;
    int64_t m_sclk_fall = kNone, m_sclk_rise = kNone;
    int64_t m_sdin_change = -(int64_t(1) << 30);
    int64_t m_ldac_fall = kNone;
    uint32_t m_dac = 0;
};

// bfm.controller_code: the controller's `bits`-bit code that the part's signed output
// code stands for (left-justified in the part's 20 bits; the low bits must be 0).
inline int64_t controller_code(const Ad5791Part& part, int64_t code, int bits, int64_t sample) {
    const int shift = part.bits - bits;
    if (shift < 0) throw ValueError("bits must be at most " + std::to_string(part.bits));
    if (code & ((int64_t(1) << shift) - 1))
        throw ProtocolError(part.name + " data violated: code " + std::to_string(code) +
                            " of sample " + std::to_string(sample) + " is not a " +
                            std::to_string(bits) + "-bit code left-justified in " +
                            std::to_string(part.bits) + " bits (DB" + std::to_string(shift - 1) +
                            "..DB0 must be 0)");
    return code >> shift;
}

// ---------------------------------------------------------------- UART

// A strict UART 8N1 receiver, `divisor` cycles per bit, LSB first (bfm.UartRxModel).
class UartRxModel {
  public:
    explicit UartRxModel(int64_t divisor) : m_div(divisor) {
        if (divisor < 1) throw ValueError("divisor must be a positive integer");
    }

    int64_t cycle = 0;
    std::vector<uint8_t> bytes;
    std::vector<int64_t> starts;

    bool busy() const { return m_start != kNone; }

    inline void step(int tx) {
        const int64_t c = cycle;
        tx = tx ? 1 : 0;
        ++cycle;
        if (m_start == kNone) {
            if (!tx) {
                m_start = c;
                m_level = 0;
                m_value = 0;
            }
            return;
        }
        const int64_t k = (c - m_start) / m_div, phase = (c - m_start) % m_div;
        if (phase == 0) {
            m_level = tx;
            if (k == 9 && !tx)
                throw ProtocolError("UART framing error: the stop bit of the byte starting in "
                                    "cycle " + std::to_string(m_start) + " is low");
            if (1 <= k && k <= 8) m_value |= tx << (k - 1);
        } else if (tx != m_level) {
            throw ProtocolError("UART bit " + std::to_string(k) + " of the byte starting in cycle " +
                                std::to_string(m_start) + " changed mid-bit in cycle " +
                                std::to_string(c));
        }
        if (k == 9 && phase == m_div - 1) {
            bytes.push_back(static_cast<uint8_t>(m_value));
            starts.push_back(m_start);
            m_start = kNone;
        }
    }

  private:
    int64_t m_div;
    int64_t m_start = kNone;
    int m_level = 1;
    int m_value = 0;
};

// One decoded telemetry frame (bfm.TelemetryFrame).
struct TelemetryFrame {
    int sequence;
    int64_t accel;
    uint64_t status;
    int64_t cycle;   // start bit of its sync byte
};

// bfm.decode_telemetry: split bytes into frames (0xA5, sequence, accel LE signed,
// status LE), for accel and status words up to 64 bits.
inline std::vector<TelemetryFrame> decode_telemetry(const uint8_t* data, size_t n,
                                                    const int64_t* starts, int accel_width,
                                                    int status_width) {
    const size_t na = static_cast<size_t>((accel_width + 7) / 8);
    const size_t ns = static_cast<size_t>((status_width + 7) / 8);
    const size_t size = 2 + na + ns;
    if (n % size)
        throw ProtocolError("telemetry: " + std::to_string(n) + " bytes are not a whole number "
                            "of " + std::to_string(size) + "-byte frames");
    std::vector<TelemetryFrame> out;
    out.reserve(n / size);
    for (size_t i = 0; i < n; i += size) {
        const uint8_t* f = data + i;
        if (f[0] != 0xA5) {
            char hx[8];
            std::snprintf(hx, sizeof hx, "0x%02x", f[0]);   // Python's {:#04x}
            throw ProtocolError("telemetry: frame at byte " + std::to_string(i) +
                                " starts with " + hx + ", needs 0xa5");
        }
        uint64_t a = 0, s = 0;
        for (size_t b = 0; b < na; ++b) a |= static_cast<uint64_t>(f[2 + b]) << (8 * b);
        for (size_t b = 0; b < ns; ++b) s |= static_cast<uint64_t>(f[2 + na + b]) << (8 * b);
        int64_t accel = static_cast<int64_t>(a);
        if (na < 8 && (a >> (8 * na - 1)) & 1) accel -= int64_t(1) << (8 * na);
        out.push_back({f[1], accel, s, starts[i]});
    }
    return out;
}

}  // namespace fbagen

#endif  // FBAGEN_BFM_H
