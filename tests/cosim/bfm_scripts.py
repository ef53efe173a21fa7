"""Short scripted pin sequences that break each converter check once (the parity tests).

At 1 GHz one cycle is 1 ns, so every datasheet limit of the table is a few
cycles and can be missed by one. The AD4003 of the scripts has tDSDO = 5 ns
instead of 10.5 ns: with the datasheet's numbers tSCK (12.3 ns) is implied by
tSCKH + tDSDO (3 + 10.5 ns), which are checked first, so a tSCK violation
could never be the first one seen.
"""

from __future__ import annotations

from fbagen.hdl.parts import (
    AD4003,
    AD5791,
    AD5791_INIT_CONTROL,
    AdcTiming,
    Ad5791Register,
    DacTiming,
    ad5791_frame,
)

CLOCK = 1e9
ADC = AD4003(t_dsdo_max_ns=5.0)
DAC = AD5791()
ADC_T = AdcTiming.for_clock(ADC, CLOCK, 60e6)
DAC_T = DacTiming.for_clock(DAC, CLOCK, 20e6)


def adc_conversion(*, conv=None, en=None, high=None, low=None, pulses=18, quiet=None,
                   sck_in_conv=None, sck_high_at_fall=False) -> list[tuple[int, int]]:
    """``(cnv, sck)`` per cycle: one conversion and read, the CNV rising edge in the first."""
    t = ADC_T
    conv = t.conv if conv is None else conv
    en = t.en if en is None else en
    high = t.sck_high if high is None else high
    low = t.sck_low if low is None else low
    quiet = max(t.quiet, t.cycle) if quiet is None else quiet
    pins = [(1, 0)] * conv
    if sck_in_conv is not None:
        pins[sck_in_conv] = (1, 1)
    if sck_high_at_fall:                  # SCK rises after tCONV, still high when CNV falls
        pins[-2:] = [(1, 1)] * 2
        pins += [(0, 1)] * high + [(0, 0)] * low
    pins += [(0, 0)] * en
    for _ in range(pulses):
        pins += [(0, 1)] * high + [(0, 0)] * low
    pins += [(0, 0)] * quiet
    return pins


def adc_script(first=None, second=None) -> list[tuple[int, int]]:
    """Idle, a conversion, then a well-timed one (its CNV rising edge checks the first)."""
    return [(0, 0)] + (first or adc_conversion()) + (second or adc_conversion())


def dac_frame(word: int, *, bits=24, lead=None, high=None, low=None, tail=None, change=None,
              ldac=True, ldac_delay=None, ldac_low=None, gap=None, sclk_late=0) -> list[tuple]:
    """``(sync_n, sclk, sdin, ldac_n, clr_n, reset_n)`` per cycle for one frame.

    SCLK idles high; SYNC falls with the MSB on SDIN; SDIN takes the next bit
    ``change`` cycles after each SCLK falling edge (default: at the rising
    edge, ``low``); SYNC rises with SCLK ``tail`` cycles after the last
    falling edge (or ``sclk_late`` cycles before SCLK); LDAC falls
    ``ldac_delay`` cycles after SYNC for ``ldac_low``.
    """
    t = DAC_T
    lead = t.lead if lead is None else lead
    high = t.sclk_high if high is None else high
    low = t.sclk_low if low is None else low
    tail = low if tail is None else tail
    change = low if change is None else change
    ldac_delay = t.ldac_delay if ldac_delay is None else ldac_delay
    ldac_low = t.ldac_low if ldac_low is None else ldac_low
    gap = max(t.sync_high, t.ldac_delay + t.ldac_low) + 2 if gap is None else gap
    b = [(word >> (23 - k)) & 1 if k < 24 else 0 for k in range(bits)]
    pins = [(0, 1, b[0], 1, 1, 1)] * lead
    sdin = b[0]
    for k in range(bits):
        if k + 1 == bits:
            pins += [(0, 0, sdin, 1, 1, 1)] * tail + [(1, 0, sdin, 1, 1, 1)] * sclk_late
            break
        for j in range(low + high):
            sdin = b[k + 1] if j >= change else b[k]
            pins.append((0, 0 if j < low else 1, sdin, 1, 1, 1))
    pins += [(1, 1, sdin, 1, 1, 1)] * ldac_delay
    pins += [(1, 1, sdin, 0 if ldac else 1, 1, 1)] * ldac_low
    pins += [(1, 1, sdin, 1, 1, 1)] * gap
    return pins


CONTROL = ad5791_frame(Ad5791Register.CONTROL, AD5791_INIT_CONTROL)
CODE = ad5791_frame(Ad5791Register.DAC, 0x5A5A5)
IDLE = [(1, 1, 0, 1, 1, 1)] * 2


def dac_script(*frames) -> list[tuple]:
    """Idle, the control frame (no LDAC), then ``frames``."""
    return IDLE + dac_frame(CONTROL, ldac=False) + [p for f in frames for p in f]


def _ldac_in_frame() -> list[tuple]:
    f = dac_frame(CODE)
    k = DAC_T.lead + 10
    f[k:k + 2] = [(*p[:3], 0, 1, 1) for p in f[k:k + 2]]
    return dac_script(f)


#: ``name: (model, pins)``: each breaks the check ``name`` (a key of fbagen/hdl/checks.py);
#: ``ok_*`` break nothing.
SCRIPTS: dict[str, tuple[str, list]] = {
    "adc_cyc": ("adc", adc_script(adc_conversion(pulses=0, quiet=ADC_T.cycle - ADC_T.conv - 100),
                                  adc_conversion())),
    "adc_quiet2": ("adc", adc_script(adc_conversion(quiet=ADC_T.quiet - ADC_T.sck_low - 1))),
    "adc_cnvh": ("adc", adc_script(adc_conversion(conv=1))),
    "adc_conv": ("adc", adc_script(adc_conversion(conv=ADC_T.conv - 1))),
    "adc_conv_sck": ("adc", adc_script(adc_conversion(sck_in_conv=ADC_T.conv // 2))),
    "adc_en": ("adc", adc_script(adc_conversion(en=ADC_T.en - 1))),
    "adc_sckl": ("adc", adc_script(adc_conversion(low=2))),
    "adc_dsdo": ("adc", adc_script(adc_conversion(low=4))),
    "adc_sck": ("adc", adc_script(adc_conversion(high=3, low=5))),
    "adc_sckh": ("adc", adc_script(adc_conversion(high=2))),
    "adc_short_read": ("adc", adc_script(adc_conversion(pulses=17))),
    "adc_long_read": ("adc", adc_script(adc_conversion(pulses=19))),
    "dac_t9": ("dac", dac_script(dac_frame(CODE, change=1))),
    "dac_t6": ("dac", dac_script(dac_frame(CODE, gap=10), dac_frame(CODE))),
    "dac_t4": ("dac", dac_script(dac_frame(CODE, lead=2))),
    "dac_t1": ("dac", dac_script(dac_frame(CODE, high=15, low=15, change=15))),
    "dac_t2": ("dac", dac_script(dac_frame(CODE, high=10, low=30, change=30))),
    "dac_t8": ("dac", dac_script(dac_frame(CODE, change=DAC_T.sclk_low + DAC_T.sclk_high - 5))),
    "dac_t3": ("dac", dac_script(dac_frame(CODE, low=10, change=10))),
    "dac_t5": ("dac", dac_script(dac_frame(CODE, tail=1, sclk_late=20))),
    "dac_t11": ("dac", dac_script(dac_frame(CODE, ldac_delay=5))),
    "dac_t10": ("dac", dac_script(dac_frame(CODE, ldac_low=2))),
    "dac_long_frame": ("dac", dac_script(dac_frame(CODE, bits=25))),
    "dac_short_frame": ("dac", dac_script(dac_frame(CODE, bits=23))),
    "dac_clamped_write": ("dac", IDLE + dac_frame(CODE)),
    "dac_ldac_in_frame": ("dac", _ldac_in_frame()),
    "dac_clamped_ldac": ("dac", IDLE + [(1, 1, 0, 0, 1, 1)] * 3),
    # SCK high across the first CNV falling edge: no check to break (it raised a TypeError
    # in the Python model while the C++ and Verilog models passed).
    "ok_sck_high_at_the_first_cnv_fall": ("adc", [(0, 0)] + adc_conversion(
        conv=ADC_T.conv + 4, sck_high_at_fall=True) + adc_conversion()),
    "ok_adc": ("adc", adc_script()),
    "ok_dac": ("dac", dac_script(dac_frame(CODE), dac_frame(CODE))),
}


def script_text(names=None) -> str:
    """The scripts as the drivers read them: ``S name`` / ``A cnv sck`` / ``D ...`` / ``E``."""
    out = []
    for name in names or SCRIPTS:
        kind, pins = SCRIPTS[name]
        out.append(f"S {name}")
        tag = "A" if kind == "adc" else "D"
        out += [f"{tag} {' '.join(str(v) for v in p)}" for p in pins]
        out.append("E")
    return "\n".join(out) + "\n"
