"""The portable core: :mod:`.wire` (framing and codecs), :mod:`.speed` (the speed loops that
run in the timer interrupt), :mod:`.board` (the state machine the main loop runs),
:mod:`.config` (what a board is). Imports only ``struct`` and ``array``."""
