"""Where and how an indicator keeps its length value: a frozen `RegisterMap` loaded from TOML.

Indicator vendors differ in everything that matters on the wire (serial settings, unit id,
function code, register address, data type, word order, scaling, decimal-point register,
zero command), so none of it is code: the client and the fake both take a `RegisterMap`.

Value model::

    raw       = registers decoded as `data_type` (word/byte order applied)
    decimals  = decimal_map[dp] if decimal_map else dp   (dp read from decimal_register)
    length_mm = raw * scale / 10**decimals + offset_mm

`encode()` is the inverse, used by the fake indicator.

Addresses are protocol (0-based) addresses, as in the request frame; a manual that lists
"40001" or "register 1" means address 0.
"""

from __future__ import annotations

import dataclasses
import math
import stat
import struct
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drivers.errors import DeviceError

MAX_MAP_BYTES = 1 << 16  # a register map is a few hundred bytes

DATA_TYPES = ("float32", "int32", "uint32", "int16", "uint16")
PARITIES = ("N", "E", "O")
ORDERS = ("big", "little")
READ_FUNCTIONS = (3, 4)

# struct format (big endian, one value) and number of 16-bit registers per data type.
_STRUCT = {"float32": ">f", "int32": ">i", "uint32": ">I", "int16": ">h", "uint16": ">H"}
_REGISTERS = {"float32": 2, "int32": 2, "uint32": 2, "int16": 1, "uint16": 1}

# TOML layout: section -> {toml key: dataclass field}.
_TOML_SECTIONS: dict[str, dict[str, str]] = {
    "device": {"name": "name", "description": "description"},
    "serial": {
        "port": "port",
        "baudrate": "baudrate",
        "parity": "parity",
        "stopbits": "stopbits",
        "bytesize": "bytesize",
    },
    "modbus": {"unit": "unit", "function": "function", "register": "register"},
    "value": {
        "format": "data_type",
        "word_order": "word_order",
        "byte_order": "byte_order",
        "scale": "scale",
        "offset_mm": "offset_mm",
        "decimal_register": "decimal_register",
        "decimal_map": "decimal_map",
    },
    "zero": {"register": "zero_register", "value": "zero_value"},
}


class RegisterMapError(DeviceError, ValueError):
    """A register map that cannot describe a real device (bad file, bad field value)."""


@dataclass(frozen=True)
class RegisterMap:
    """Everything device-specific about one indicator type. Immutable; see module docstring."""

    name: str = "custom"
    description: str = ""
    # serial line
    port: str | None = None
    baudrate: int = 9600
    parity: str = "N"
    stopbits: int = 1
    bytesize: int = 8
    # modbus
    unit: int = 1
    function: int = 3
    register: int = 0
    # value encoding
    data_type: str = "float32"
    word_order: str = "big"
    byte_order: str = "big"
    scale: float = 1.0
    offset_mm: float = 0.0
    decimal_register: int | None = None
    decimal_map: tuple[int, ...] | None = None
    # zero / tare command: write `zero_value` to `zero_register` with function 06
    zero_register: int | None = None
    zero_value: int = 1

    def __post_init__(self) -> None:
        if isinstance(self.decimal_map, list):
            object.__setattr__(self, "decimal_map", tuple(self.decimal_map))
        if isinstance(self.parity, str):
            object.__setattr__(self, "parity", self.parity.upper()[:1])
        self._validate()

    def _validate(self) -> None:
        def bad(field: str, value: Any, why: str) -> RegisterMapError:
            return RegisterMapError(f"register map {self.name!r}: {field}={value!r} {why}")

        def is_int(value: Any) -> bool:
            return isinstance(value, int) and not isinstance(value, bool)

        if not is_int(self.baudrate) or self.baudrate <= 0:
            raise bad("baudrate", self.baudrate, "must be a positive integer")
        if self.parity not in PARITIES:
            raise bad("parity", self.parity, f"must be one of {', '.join(PARITIES)}")
        if self.stopbits not in (1, 2):
            raise bad("stopbits", self.stopbits, "must be 1 or 2")
        if self.bytesize not in (7, 8):
            raise bad("bytesize", self.bytesize, "must be 7 or 8")
        if not is_int(self.unit) or not 1 <= self.unit <= 247:
            raise bad("unit", self.unit, "must be a Modbus unit id 1..247")
        if self.function not in READ_FUNCTIONS:
            raise bad("function", self.function, "must be 3 (holding) or 4 (input registers)")
        for field in ("register", "decimal_register", "zero_register"):
            value = getattr(self, field)
            if value is None and field != "register":
                continue
            if not is_int(value) or not 0 <= value <= 0xFFFF:
                raise bad(field, value, "must be a register address 0..65535 (0-based)")
        if self.data_type not in DATA_TYPES:
            raise bad("format", self.data_type, f"must be one of {', '.join(DATA_TYPES)}")
        if self.register + self.register_count - 1 > 0xFFFF:
            raise bad("register", self.register, "leaves no room for the value's registers")
        for field in ("word_order", "byte_order"):
            if getattr(self, field) not in ORDERS:
                raise bad(field, getattr(self, field), "must be 'big' or 'little'")
        for field in ("scale", "offset_mm"):
            value = getattr(self, field)
            if not isinstance(value, int | float) or isinstance(value, bool):
                raise bad(field, value, "must be a number")
            if not math.isfinite(value):
                raise bad(field, value, "must be finite")
        if self.scale == 0:
            raise bad("scale", self.scale, "must not be zero")
        if self.decimal_map is not None:
            if self.decimal_register is None:
                raise bad("decimal_map", self.decimal_map, "needs a decimal_register")
            if not self.decimal_map or not all(is_int(d) and 0 <= d <= 9 for d in self.decimal_map):
                raise bad("decimal_map", self.decimal_map, "must list decimal places 0..9")
        if not is_int(self.zero_value) or not 0 <= self.zero_value <= 0xFFFF:
            raise bad("zero value", self.zero_value, "must be a 16-bit register value")

    # -- construction ---------------------------------------------------------------------

    @classmethod
    def from_toml(cls, path: str | Path) -> RegisterMap:
        """Load a map from a TOML file (layout: see fixtures/indicators/generic-float32.toml)."""
        path = Path(path)
        try:
            info = path.stat()
            if not stat.S_ISREG(info.st_mode):
                kind = "a folder" if stat.S_ISDIR(info.st_mode) else "not a regular file"
                raise RegisterMapError(f"{path}: {kind}, expected a register map TOML file")
            with path.open("rb") as handle:
                data = handle.read(MAX_MAP_BYTES + 1)  # bounded: never hangs on a device
        except OSError as exc:
            raise RegisterMapError(f"{path}: cannot read register map: {exc.strerror}") from None
        if len(data) > MAX_MAP_BYTES:
            raise RegisterMapError(
                f"{path}: larger than {MAX_MAP_BYTES} bytes, not a register map TOML file"
            )
        try:
            doc = tomllib.loads(data.decode("utf-8"))
        except UnicodeDecodeError:
            raise RegisterMapError(f"{path}: not UTF-8 text, not a register map TOML") from None
        except tomllib.TOMLDecodeError as exc:
            raise RegisterMapError(f"{path}: not valid TOML: {exc}") from None
        try:
            return cls.from_dict(doc, default_name=path.stem)
        except RegisterMapError as exc:
            raise RegisterMapError(f"{path}: {exc}") from None

    @classmethod
    def from_dict(cls, doc: dict[str, Any], default_name: str = "custom") -> RegisterMap:
        """Build a map from the TOML document structure (sections as nested dicts)."""
        kwargs: dict[str, Any] = {"name": default_name}
        for section, body in doc.items():
            if section not in _TOML_SECTIONS:
                known = ", ".join(_TOML_SECTIONS)
                raise RegisterMapError(f"unknown section [{section}] (known: {known})")
            if not isinstance(body, dict):
                raise RegisterMapError(f"[{section}] must be a table")
            fields = _TOML_SECTIONS[section]
            for key, value in body.items():
                if key not in fields:
                    raise RegisterMapError(
                        f"unknown key {key!r} in [{section}] (known: {', '.join(fields)})"
                    )
                kwargs[fields[key]] = value
        try:
            return cls(**kwargs)
        except TypeError as exc:  # a wrongly typed value that reached a comparison
            raise RegisterMapError(f"bad value in register map: {exc}") from None

    def replace(self, **changes: Any) -> RegisterMap:
        """A copy with some fields changed (validated like a new map)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """The TOML document structure of this map (None fields left out)."""
        doc: dict[str, dict[str, Any]] = {}
        for section, fields in _TOML_SECTIONS.items():
            body = {}
            for key, field in fields.items():
                value = getattr(self, field)
                if value is None:
                    continue
                body[key] = list(value) if isinstance(value, tuple) else value
            if body:
                doc[section] = body
        return doc

    def writable(self, address: int, count: int = 1) -> bool:
        """Whether a write of `count` registers from `address` touches only writable
        registers: the zero command's register is the map's one writable register (the
        value and the decimal point are the indicator's read-only measurements)."""
        return self.zero_register is not None and count == 1 and address == self.zero_register

    # -- encoding -------------------------------------------------------------------------

    @property
    def register_count(self) -> int:
        """How many 16-bit registers the value occupies."""
        return _REGISTERS[self.data_type]

    def decimals_from_register(self, dp_register_value: int) -> int:
        """Decimal places meant by the value read from `decimal_register`."""
        if self.decimal_map is None:
            if not 0 <= dp_register_value <= 9:
                raise RegisterMapError(
                    f"register map {self.name!r}: decimal point register "
                    f"{self.decimal_register} reads {dp_register_value}, expected 0..9"
                )
            return dp_register_value
        if not 0 <= dp_register_value < len(self.decimal_map):
            raise RegisterMapError(
                f"register map {self.name!r}: decimal point register {self.decimal_register} "
                f"reads {dp_register_value}, decimal_map has {len(self.decimal_map)} entries"
            )
        return self.decimal_map[dp_register_value]

    def decimal_register_value(self, decimals: int) -> int:
        """Inverse of `decimals_from_register` (used by the fake)."""
        if self.decimal_map is None:
            return decimals
        if decimals not in self.decimal_map:
            raise RegisterMapError(
                f"register map {self.name!r}: {decimals} decimals not in decimal_map"
            )
        return self.decimal_map.index(decimals)

    def _to_words(self, payload: bytes) -> list[int]:
        words = [payload[i : i + 2] for i in range(0, len(payload), 2)]
        if self.byte_order == "little":
            words = [w[::-1] for w in words]
        if self.word_order == "little":
            words.reverse()
        return [int.from_bytes(w, "big") for w in words]

    def _from_words(self, registers: list[int]) -> bytes:
        words = [r.to_bytes(2, "big") for r in registers]
        if self.word_order == "little":
            words.reverse()
        if self.byte_order == "little":
            words = [w[::-1] for w in words]
        return b"".join(words)

    def decode_raw(self, registers: list[int]) -> float | int:
        """The raw number held by the value's registers."""
        if len(registers) != self.register_count:
            raise RegisterMapError(
                f"register map {self.name!r}: {self.data_type} needs {self.register_count} "
                f"registers, got {len(registers)}"
            )
        return struct.unpack(_STRUCT[self.data_type], self._from_words(registers))[0]

    def decode(self, registers: list[int], decimals: int = 0) -> float:
        """Length in mm from the value's registers."""
        raw = self.decode_raw(registers)
        return float(raw) * self.scale / 10**decimals + self.offset_mm

    def encode_raw(self, raw: float | int) -> list[int]:
        """Registers holding `raw` (ints are rounded and clamped to the type's range)."""
        fmt = _STRUCT[self.data_type]
        if self.data_type != "float32":
            bits = 8 * struct.calcsize(fmt)
            signed = fmt[-1].islower()
            lo, hi = (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1) if signed else (0, 2**bits - 1)
            raw = min(max(round(raw), lo), hi)
        return self._to_words(struct.pack(fmt, raw))

    def encode(self, length_mm: float, decimals: int = 0) -> list[int]:
        """Registers a device following this map would hold for `length_mm` (the fake's side)."""
        return self.encode_raw((length_mm - self.offset_mm) * 10**decimals / self.scale)



# The map the fake indicator and the virtual cell use (fixtures/indicators/generic-float32.toml
# holds the same values; a unit test keeps the two in step).
GENERIC_FLOAT32 = RegisterMap(
    name="generic-float32",
    description="Generic indicator: length in mm as IEEE-754 float32, high word first.",
    baudrate=115200,
    parity="N",
    stopbits=1,
    unit=1,
    function=3,
    register=0,
    data_type="float32",
    word_order="big",
    scale=1.0,
    zero_register=16,
    zero_value=1,
)
