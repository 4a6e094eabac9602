"""A small numpy reader and writer for PLY files (ascii, binary little/big endian).

trimesh's PLY reader is fine for plain meshes but not for everything the scene datasets put
in their files (Replica's per-face ``object_id`` next to quad faces, PROX-E's label-carrying
red channel read without any colour conversion). This module reads any PLY into plain
arrays, property by property, and writes the binary files of ssomotion's own scene format.

Data model:

* A fixed-size property (``property float x``) becomes a ``(N,)`` array of its declared
  dtype (native byte order).
* A list property (``property list uchar int vertex_indices``) becomes a :class:`PlyList`:
  ``counts (N,) int64`` plus the concatenated ``values``. Binary elements whose lists all
  have a constant length (every triangle mesh, every quad mesh) are read in one
  ``np.frombuffer`` call; anything else falls back to a record-by-record parse.

Every problem with the file (no ``ply`` magic, a header that does not end, a body shorter
than the header declares, a non-numeric ascii token) is an :class:`InputFileError` that
names the file and says what was expected.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np

from ssomotion.errors import InputFileError
from ssomotion.io import atomic_path

#: PLY scalar type names (both spellings) -> numpy type code (no byte order).
PLY_TYPES: dict[str, str] = {
    "char": "i1", "int8": "i1",
    "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4",
    "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4",
    "double": "f8", "float64": "f8",
}
#: numpy type code -> the PLY name the writer uses.
_PLY_NAME_OF: dict[str, str] = {"i1": "char", "u1": "uchar", "i2": "short", "u2": "ushort",
                                "i4": "int", "u4": "uint", "f4": "float", "f8": "double"}
_FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}
_HEADER_CHUNK = 1 << 16
_MAX_HEADER = 1 << 22


# ---------------------------------------------------------------------------- data types
@dataclass(frozen=True)
class PlyProperty:
    """One declared property: a scalar, or a list when ``count_type`` is set.

    Attributes:
        name: property name.
        type: numpy type code of the value(s), e.g. ``"f4"`` (no byte order).
        count_type: numpy type code of a list's length prefix, or ``None`` for a scalar.
    """

    name: str
    type: str
    count_type: str | None = None

    @property
    def is_list(self) -> bool:
        return self.count_type is not None


@dataclass(frozen=True)
class PlyElementSpec:
    """An ``element`` line of the header and the properties declared under it."""

    name: str
    count: int
    properties: tuple[PlyProperty, ...]

    @property
    def has_lists(self) -> bool:
        return any(p.is_list for p in self.properties)

    def property(self, name: str) -> PlyProperty | None:
        return next((p for p in self.properties if p.name == name), None)


@dataclass(frozen=True)
class PlyHeader:
    """A parsed PLY header.

    Attributes:
        format: ``ascii``, ``binary_little_endian`` or ``binary_big_endian``.
        elements: element declarations in file order.
        comments: the ``comment`` lines' text, in order.
        data_offset: byte offset of the body (just after ``end_header`` and its newline).
    """

    format: str
    elements: tuple[PlyElementSpec, ...]
    comments: tuple[str, ...]
    data_offset: int

    def element(self, name: str) -> PlyElementSpec | None:
        return next((e for e in self.elements if e.name == name), None)


@dataclass(frozen=True)
class PlyList:
    """A list property's values: ``counts (N,) int64`` lengths, ``values (sum(counts),)``."""

    counts: np.ndarray
    values: np.ndarray

    @classmethod
    def from_rows(cls, rows: np.ndarray) -> "PlyList":
        """Wrap a rectangular ``(N, k)`` array (every list of length ``k``)."""
        rows = np.asarray(rows)
        return cls(np.full(len(rows), rows.shape[1], dtype=np.int64), rows.reshape(-1))

    def rectangular(self) -> np.ndarray | None:
        """``(N, k)`` view when every list has the same length ``k``, else ``None``."""
        if len(self.counts) == 0:
            return self.values.reshape(0, 0)
        k = int(self.counts[0])
        if not (self.counts == k).all():
            return None
        return self.values.reshape(len(self.counts), k)


@dataclass
class PlyData:
    """A read PLY file: its header and, per element name, its property arrays."""

    header: PlyHeader
    elements: dict[str, dict[str, np.ndarray | PlyList]] = field(default_factory=dict)

    def count(self, element: str) -> int:
        spec = self.header.element(element)
        return spec.count if spec is not None else 0


# ---------------------------------------------------------------------------- header
def read_ply_header(path: str | Path) -> PlyHeader:
    """Parse only the header of the PLY file at ``path`` (cheap: reads a few kilobytes)."""
    path = Path(path)
    with _open(path) as fh:
        head = b""
        while b"end_header" not in head and len(head) < _MAX_HEADER:
            chunk = fh.read(_HEADER_CHUNK)
            if not chunk:
                break
            head += chunk
    return parse_ply_header(head, path)


def parse_ply_header(buf: bytes, path: str | Path) -> PlyHeader:
    """Parse the header at the start of ``buf`` (the file's bytes); ``path`` names errors."""
    if not buf.startswith(b"ply"):
        raise InputFileError(path, "not a PLY file (it does not start with the 'ply' magic line)")
    end = buf.find(b"end_header")
    if end < 0:
        raise InputFileError(path, "truncated PLY header: no 'end_header' line")
    body = end + len(b"end_header")
    if buf[body:body + 2] == b"\r\n":
        body += 2
    elif buf[body:body + 1] in (b"\n", b"\r"):
        body += 1
    text = buf[:end].decode("latin-1")
    fmt, elements, comments = None, [], []
    for lineno, line in enumerate(text.splitlines()[1:], start=2):
        words = line.split()
        if not words or words[0] in ("obj_info",):
            continue
        key = words[0]
        if key == "comment":
            comments.append(line.strip()[len("comment"):].strip())
        elif key == "format":
            fmt = _parse_format(words, path, lineno)
        elif key == "element":
            elements.append(_parse_element(words, path, lineno))
        elif key == "property":
            if not elements:
                raise InputFileError(path, f"PLY header line {lineno}: 'property' before any 'element'")
            elements[-1][2].append(_parse_property(words, path, lineno))
        else:
            raise InputFileError(path, f"PLY header line {lineno}: unexpected keyword {key!r}")
    if fmt is None:
        raise InputFileError(path, "PLY header has no 'format' line")
    specs = tuple(PlyElementSpec(n, c, tuple(p)) for n, c, p in elements)
    return PlyHeader(fmt, specs, tuple(comments), body)


def _parse_format(words: list[str], path: Path, lineno: int) -> str:
    if len(words) < 2 or words[1] not in _FORMATS:
        raise InputFileError(path, f"PLY header line {lineno}: format must be one of {sorted(_FORMATS)}, got {' '.join(words[1:])!r}")
    return words[1]


def _parse_element(words: list[str], path: Path, lineno: int) -> tuple[str, int, list]:
    if len(words) != 3 or not words[2].isdigit():
        raise InputFileError(path, f"PLY header line {lineno}: expected 'element <name> <count>', got {' '.join(words)!r}")
    return words[1], int(words[2]), []


def _parse_property(words: list[str], path: Path, lineno: int) -> PlyProperty:
    def code(t: str) -> str:
        if t not in PLY_TYPES:
            raise InputFileError(path, f"PLY header line {lineno}: unknown property type {t!r}")
        return PLY_TYPES[t]

    if len(words) == 5 and words[1] == "list":
        return PlyProperty(words[4], code(words[3]), code(words[2]))
    if len(words) == 3:
        return PlyProperty(words[2], code(words[1]))
    raise InputFileError(path, f"PLY header line {lineno}: malformed property line {' '.join(words)!r}")


# ---------------------------------------------------------------------------- body
def read_ply(path: str | Path) -> PlyData:
    """Read the PLY file at ``path`` into arrays (see the module docstring for the layout)."""
    path = Path(path)
    with _open(path) as fh:
        buf = fh.read()
    header = parse_ply_header(buf, path)
    data = PlyData(header)
    if header.format == "ascii":
        _read_ascii_body(buf, header, data, path)
    else:
        _read_binary_body(buf, header, data, path)
    return data


def _open(path: Path):
    if not path.exists():
        raise InputFileError(path, "file not found")
    if path.is_dir():
        raise InputFileError(path, "is a directory; expected a PLY file")
    try:
        return path.open("rb")
    except OSError as e:
        raise InputFileError(path, f"cannot be read ({e.strerror})") from None


def _read_binary_body(buf: bytes, header: PlyHeader, data: PlyData, path: Path) -> None:
    order = _FORMATS[header.format]
    offset = header.data_offset
    for spec in header.elements:
        reader = _read_binary_fixed if not spec.has_lists else _read_binary_lists
        columns, offset = reader(buf, offset, spec, order, path)
        data.elements[spec.name] = columns


def _truncated(path: Path, spec: PlyElementSpec, what: str) -> InputFileError:
    return InputFileError(path, f"truncated or corrupt PLY: the header declares {spec.count} {spec.name!r} records but {what}")


def _read_binary_fixed(buf: bytes, offset: int, spec: PlyElementSpec, order: str, path: Path):
    """Read an element without list properties in one ``np.frombuffer`` call."""
    dtype = np.dtype([(p.name, order + p.type) for p in spec.properties])
    need = dtype.itemsize * spec.count
    if offset + need > len(buf):
        raise _truncated(path, spec, f"only {len(buf) - offset} of their {need} bytes are in the file")
    rec = np.frombuffer(buf, dtype=dtype, count=spec.count, offset=offset)
    columns = {p.name: rec[p.name].astype(p.type) for p in spec.properties}
    return columns, offset + need


def _read_binary_lists(buf: bytes, offset: int, spec: PlyElementSpec, order: str, path: Path):
    """Read an element with list properties: constant-length fast path, else record by record."""
    if spec.count == 0:
        return _empty_columns(spec), offset
    lengths = _first_record_list_lengths(buf, offset, spec, order, path)
    dtype = _constant_list_dtype(spec, lengths, order)
    fit = min(spec.count, (len(buf) - offset) // dtype.itemsize)
    rec = np.frombuffer(buf, dtype=dtype, count=fit, offset=offset)
    if all((rec[_count_field(p)] == lengths[p.name]).all() for p in spec.properties if p.is_list):
        if fit == spec.count:
            return _columns_from_constant(rec, spec, lengths), offset + dtype.itemsize * fit
        if offset + dtype.itemsize * fit + (spec.count - fit) * _min_record_size(spec) > len(buf):
            raise _truncated(path, spec, f"only {fit} of them fit in the file")
    return _read_binary_records(buf, offset, spec, order, path)


def _min_record_size(spec: PlyElementSpec) -> int:
    """Bytes of a record whose lists are all empty (a lower bound on any record's size)."""
    return sum(np.dtype(p.count_type if p.is_list else p.type).itemsize for p in spec.properties)


def _count_field(p: PlyProperty | str) -> str:
    """Name of the hidden structured-dtype field holding a list property's length."""
    return f"__count_{p if isinstance(p, str) else p.name}"


def _first_record_list_lengths(buf: bytes, offset: int, spec: PlyElementSpec, order: str, path: Path) -> dict[str, int]:
    """Length of each list property in the element's first record."""
    lengths: dict[str, int] = {}
    for p in spec.properties:
        if p.is_list:
            (n,) = _unpack(buf, offset, order + p.count_type, spec, path)
            offset += np.dtype(p.count_type).itemsize
            lengths[p.name] = int(n)
            offset += int(n) * np.dtype(p.type).itemsize
        else:
            offset += np.dtype(p.type).itemsize
    return lengths


def _constant_list_dtype(spec: PlyElementSpec, lengths: Mapping[str, int], order: str) -> np.dtype:
    fields = []
    for p in spec.properties:
        if p.is_list:
            fields.append((_count_field(p), order + p.count_type))
            fields.append((p.name, order + p.type, (lengths[p.name],)))
        else:
            fields.append((p.name, order + p.type))
    return np.dtype(fields)


def _columns_from_constant(rec: np.ndarray, spec: PlyElementSpec, lengths: Mapping[str, int]) -> dict:
    columns: dict[str, np.ndarray | PlyList] = {}
    for p in spec.properties:
        values = rec[p.name].astype(p.type)
        columns[p.name] = PlyList.from_rows(values.reshape(len(rec), lengths[p.name])) if p.is_list else values
    return columns


def _unpack(buf: bytes, offset: int, fmt: str, spec: PlyElementSpec, path: Path) -> tuple:
    st = struct.Struct(_struct_code(fmt))
    if offset + st.size > len(buf):
        raise _truncated(path, spec, "the file ends inside them")
    return st.unpack_from(buf, offset)


def _struct_code(np_code: str) -> str:
    order, t = np_code[0], np_code[1:]
    return order + {"i1": "b", "u1": "B", "i2": "h", "u2": "H", "i4": "i", "u4": "I", "f4": "f", "f8": "d"}[t]


def _read_binary_records(buf: bytes, offset: int, spec: PlyElementSpec, order: str, path: Path):
    """General (slow) path: parse one record at a time; lists may have any length."""
    values: dict[str, list] = {p.name: [] for p in spec.properties}
    counts: dict[str, list] = {p.name: [] for p in spec.properties if p.is_list}
    size = {t: np.dtype(t).itemsize for t in PLY_TYPES.values()}
    for _ in range(spec.count):
        for p in spec.properties:
            if p.is_list:
                (n,) = _unpack(buf, offset, order + p.count_type, spec, path)
                offset += size[p.count_type]
                fmt = f"{order}{n}{_struct_code(order + p.type)[1:]}"
                if offset + n * size[p.type] > len(buf):
                    raise _truncated(path, spec, "the file ends inside them")
                values[p.name].extend(struct.unpack_from(fmt, buf, offset))
                counts[p.name].append(n)
                offset += n * size[p.type]
            else:
                values[p.name].extend(_unpack(buf, offset, order + p.type, spec, path))
                offset += size[p.type]
    return _assemble_columns(spec, values, counts), offset


def _assemble_columns(spec: PlyElementSpec, values: Mapping[str, Sequence], counts: Mapping[str, Sequence]) -> dict:
    columns: dict[str, np.ndarray | PlyList] = {}
    for p in spec.properties:
        arr = np.asarray(values[p.name], dtype=np.float64 if p.type[0] == "f" else np.int64).astype(p.type)
        columns[p.name] = PlyList(np.asarray(counts[p.name], dtype=np.int64), arr) if p.is_list else arr
    return columns


def _empty_columns(spec: PlyElementSpec) -> dict:
    return _assemble_columns(spec, {p.name: [] for p in spec.properties}, {p.name: [] for p in spec.properties})


def _read_ascii_body(buf: bytes, header: PlyHeader, data: PlyData, path: Path) -> None:
    lines = [ln for ln in buf[header.data_offset:].decode("latin-1").splitlines() if ln.strip()]
    start = 0
    for spec in header.elements:
        block = lines[start:start + spec.count]
        if len(block) < spec.count:
            raise _truncated(path, spec, f"only {len(block)} of those lines are in the file")
        data.elements[spec.name] = _parse_ascii_element(block, spec, path)
        start += spec.count


def _ascii_numbers(tokens: Sequence[str], spec: PlyElementSpec, path: Path) -> np.ndarray:
    try:
        return np.asarray(tokens, dtype=np.float64)
    except ValueError:
        raise InputFileError(path, f"corrupt ascii PLY: non-numeric value in the {spec.name!r} records") from None


def _parse_ascii_element(block: list[str], spec: PlyElementSpec, path: Path) -> dict:
    """Parse ``spec.count`` ascii lines; one vectorised pass when every line has the same layout."""
    if spec.count == 0:
        return _empty_columns(spec)
    first = _ascii_numbers(block[0].split(), spec, path)
    lengths, width = _ascii_layout(first, spec, path)
    tokens = " ".join(block).split()
    if len(tokens) == width * spec.count:
        table = _ascii_numbers(tokens, spec, path).reshape(spec.count, width)
        if _ascii_counts_constant(table, spec, lengths):
            return _ascii_columns_constant(table, spec, lengths)
    return _ascii_records(block, spec, path)


def _ascii_layout(row: np.ndarray, spec: PlyElementSpec, path: Path) -> tuple[dict[str, int], int]:
    """List lengths and number of tokens of one ascii record."""
    lengths, pos = {}, 0
    for p in spec.properties:
        if pos >= len(row):
            raise InputFileError(path, f"corrupt ascii PLY: a {spec.name!r} record has too few values")
        if p.is_list:
            lengths[p.name] = int(row[pos])
            pos += 1 + int(row[pos])
        else:
            pos += 1
    if pos > len(row):
        raise InputFileError(path, f"corrupt ascii PLY: a {spec.name!r} record has too few values")
    return lengths, pos


def _ascii_counts_constant(table: np.ndarray, spec: PlyElementSpec, lengths: Mapping[str, int]) -> bool:
    col = 0
    for p in spec.properties:
        if p.is_list:
            if not (table[:, col] == lengths[p.name]).all():
                return False
            col += 1 + lengths[p.name]
        else:
            col += 1
    return True


def _ascii_columns_constant(table: np.ndarray, spec: PlyElementSpec, lengths: Mapping[str, int]) -> dict:
    columns: dict[str, np.ndarray | PlyList] = {}
    col = 0
    for p in spec.properties:
        if p.is_list:
            k = lengths[p.name]
            columns[p.name] = PlyList.from_rows(table[:, col + 1:col + 1 + k].astype(p.type))
            col += 1 + k
        else:
            columns[p.name] = table[:, col].astype(p.type)
            col += 1
    return columns


def _ascii_records(block: list[str], spec: PlyElementSpec, path: Path) -> dict:
    values: dict[str, list] = {p.name: [] for p in spec.properties}
    counts: dict[str, list] = {p.name: [] for p in spec.properties if p.is_list}
    for line in block:
        row = _ascii_numbers(line.split(), spec, path)
        lengths, width = _ascii_layout(row, spec, path)
        if width != len(row):
            raise InputFileError(path, f"corrupt ascii PLY: a {spec.name!r} record has {len(row)} values, expected {width}")
        pos = 0
        for p in spec.properties:
            if p.is_list:
                n = lengths[p.name]
                values[p.name].extend(row[pos + 1:pos + 1 + n])
                counts[p.name].append(n)
                pos += 1 + n
            else:
                values[p.name].append(row[pos])
                pos += 1
    return _assemble_columns(spec, values, counts)


# ---------------------------------------------------------------------------- polygons
def triangulate(polygons: PlyList) -> tuple[np.ndarray, np.ndarray]:
    """Fan-triangulate polygons (triangles pass through, a quad ``abcd`` gives ``abc, acd``).

    Args:
        polygons: vertex-index lists, one per face, any lengths (faces with < 3 indices
            give no triangle).

    Returns:
        ``triangles (T, 3) int64`` and ``source (T,) int64``: the index of the polygon each
        triangle came from (to carry per-face properties such as Replica's ``object_id``).
    """
    counts = polygons.counts.astype(np.int64)
    values = polygons.values.astype(np.int64)
    rows = polygons.rectangular()
    if rows is not None and rows.shape[1] >= 3:  # constant length k: k - 2 triangles per row
        rows = rows.astype(np.int64)
        k = rows.shape[1]
        fan = np.stack([np.stack([rows[:, 0], rows[:, i + 1], rows[:, i + 2]], axis=1) for i in range(k - 2)], axis=1)
        return fan.reshape(-1, 3), np.repeat(np.arange(len(rows), dtype=np.int64), k - 2)
    per_poly = np.clip(counts - 2, 0, None)
    source = np.repeat(np.arange(len(counts), dtype=np.int64), per_poly)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    first_tri = np.concatenate([[0], np.cumsum(per_poly)[:-1]]).astype(np.int64)
    k = np.arange(len(source), dtype=np.int64) - first_tri[source]  # 0 .. count-3 within a polygon
    base = starts[source]
    tris = np.stack([values[base], values[base + k + 1], values[base + k + 2]], axis=1)
    return tris, source


# ---------------------------------------------------------------------------- writer
@dataclass(frozen=True)
class PlyOutElement:
    """An element to write: ``columns`` maps property name -> ``(N,)`` array (a scalar
    property of that array's dtype) or ``(N, k)`` array (a ``list uchar`` property of
    constant length ``k``)."""

    name: str
    columns: Mapping[str, np.ndarray]


def encode_ply(elements: Iterable[PlyOutElement], comments: Iterable[str] = ()) -> bytes:
    """The bytes of a binary little-endian PLY holding ``elements`` (in order)."""
    header = ["ply", "format binary_little_endian 1.0"] + [f"comment {c}" for c in comments]
    body = []
    for el in elements:
        rec, lines = _element_records(el)
        header.append(f"element {el.name} {len(rec)}")
        header.extend(lines)
        body.append(rec.tobytes())
    header.append("end_header")
    return ("\n".join(header) + "\n").encode("ascii") + b"".join(body)


def write_ply(path: str | Path, elements: Iterable[PlyOutElement], comments: Iterable[str] = ()) -> Path:
    """Write :func:`encode_ply`'s bytes to ``path`` atomically (:func:`ssomotion.io.atomic_path`)."""
    path = Path(path)
    data = encode_ply(elements, comments)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return path


def _element_records(el: PlyOutElement) -> tuple[np.ndarray, list[str]]:
    """A little-endian structured array holding ``el``'s records, and its header lines."""
    lengths = {len(np.asarray(a)) for a in el.columns.values()}
    if len(lengths) > 1:
        raise ValueError(f"PLY element {el.name!r}: columns of different lengths {sorted(lengths)}")
    n = lengths.pop() if lengths else 0
    fields, lines, parts = [], [], []
    for name, arr in el.columns.items():
        arr = np.asarray(arr)
        code = arr.dtype.str[1:]
        if code not in _PLY_NAME_OF:
            raise ValueError(f"PLY property {name!r}: dtype {arr.dtype} has no PLY type")
        if arr.ndim == 2:
            fields += [(_count_field(name), "u1"), (name, "<" + code, (arr.shape[1],))]
            lines.append(f"property list uchar {_PLY_NAME_OF[code]} {name}")
            parts += [np.full(n, arr.shape[1], np.uint8), arr]
        else:
            fields.append((name, "<" + code))
            lines.append(f"property {_PLY_NAME_OF[code]} {name}")
            parts.append(arr)
    rec = np.empty(n, dtype=np.dtype(fields))
    for (fname, *_), part in zip(fields, parts):
        rec[fname] = part
    return rec, lines
