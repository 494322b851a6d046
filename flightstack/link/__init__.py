"""The companion's link layer: the only code that imports pymavlink or opens sockets.

Messages become typed topics in the papers' z-up frames (ENU world, FLU body,
see `frames`); setpoints and commands become messages. Bad messages are
rejected and counted, none is dropped silently.
"""
