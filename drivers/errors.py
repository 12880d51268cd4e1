"""The drivers package's exception tree."""


class DriverError(Exception):
    """Root of every error a driver raises on purpose."""


class FrameError(DriverError, ValueError):
    """Bytes that do not form a valid packet or telegram."""


class DeviceTimeout(DriverError, TimeoutError):
    """The device did not answer within a named timeout."""


class DeviceUnavailable(DriverError, ConnectionError):
    """The device is not connected (unplugged, not yet synchronised, or closed)."""
