"""Board files: which FPGA board, which part, and where the converters plug in.

A board file (``boards/<name>.toml``; the format is in ``boards/README.md``)
names an amaranth-boards platform class, the part it expects, the clock and
reset resources, the pins of the AD4003 ADC and the AD5791 DAC on connectors
(Pmod pin numbers, or header pin names such as the ULX3S's ``"0+"``, resolved
to FPGA pins by amaranth-boards), the UART TX and the two LEDs, and the I/O
standard. Pin names of the FPGA live only in amaranth-boards; the board file
holds connector pins. The platform's :class:`Family` decides what applies: a
Xilinx 7-series board gets an MMCME2 and Vivado's IOSTANDARD/DRIVE/SLEW, an
ECP5 board the EHXPLLL and the Lattice platform's IO_TYPE/DRIVE/SLEWRATE.

:func:`load_board` validates everything it can before any HDL is built; every
error names the file and the key: ``arty_a7_35.toml: adc.cnv must be ...,
not ...``. A board is found by name in the board directory
(:func:`boards_dir`: ``fbagen/_data/boards`` in a wheel, ``boards/`` in the
repository) or given as a path to a ``.toml`` file.

The package: :mod:`.model` (the types, the clock check), :mod:`.files` (finding
and reading board files).
"""

from __future__ import annotations

from .files import (MAX_TRACE_DELAY_NS, available_boards, boards_dir, family_of, have_part,
                    load_board, platform_iostandard)
from .model import (ADC_SIGNALS, DAC_SIGNALS, INPUT_SIGNALS, Analog, Board, ConnectorWiring,
                    Family, IoStandard, IoStyle, Part, PlatformPin, Slew, board_mmcm, board_pll,
                    check_clock)

__all__ = ["Family", "IoStandard", "Slew", "Part", "PlatformPin", "ConnectorWiring", "IoStyle",
           "Analog", "Board", "ADC_SIGNALS", "DAC_SIGNALS", "boards_dir", "available_boards",
           "load_board", "check_clock", "board_mmcm", "board_pll", "INPUT_SIGNALS", "family_of",
           "have_part", "platform_iostandard", "MAX_TRACE_DELAY_NS"]
