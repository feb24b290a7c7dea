"""Boot entry point on the Pico (copied to the board's root as main.py).

Runs the reference motor-board firmware, unless GP15 is tied to GND at power-up (safe mode:
the REPL stays usable for a reflash). See docs/hardware.md, "Flashing the Pico".
"""

from firmware import pico_main

pico_main.run()
