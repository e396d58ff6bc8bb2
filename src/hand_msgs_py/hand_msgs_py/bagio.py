"""rosbag2 bag I/O over rclpy messages, shared by the simulator, the CLIs and the evaluator.

Writing goes through ``rosbags`` (pure Python): messages are CDR-serialized with rclpy, connections carry the
message definition and RIHS01 hash from the rosbags ROS 2 Jazzy typestore, and latched topics are recorded with
transient-local ``offered_qos_profiles`` so players re-latch them.  A bag is written into a hidden temp directory
next to the target and renamed into place on a clean close, so the target path never holds a half bag.  Every bag
gets a ``SHA256SUMS`` sidecar (``sha256sum`` format) that :class:`BagReader` verifies.

MCAP files are written by :class:`hand_msgs_py.mcapfile.McapStorage` (through :func:`rosbag2_writer`): chunk,
data-section and summary CRCs, ``topic_type_hash`` per channel, ``ros_distro: jazzy``.  :class:`BagReader` reads
MCAP messages itself: a bag with ``SHA256SUMS`` is hashed when it is opened, one without (a recording cut short by a
crash, a foreign bag) is CRC-checked in full; with ``verify=False`` each chunk's CRC is checked as it is read.
Corruption is a :class:`BagError` naming the file and the chunk, never a decompressor's traceback, or, with
``skip_corrupt``, a chunk left out and listed in :attr:`BagReader.skipped`.

Compression: ``storage="mcap", compression="zstd"`` zstd-compresses MCAP chunks (rosbags' ``STORAGE`` mode, what
``ros2 bag record --storage mcap --storage-preset-profile zstd_fast`` produces); ``storage="sqlite3",
compression="zstd"`` compresses each message (rosbag2 ``message`` mode), because sqlite3 has no storage-side
compression.
"""

from __future__ import annotations

import array
import hashlib
import importlib
import os
import shutil
import struct
import tempfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import yaml
from numpy.typing import ArrayLike
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.interfaces import (
    Connection,
    MessageDefinitionFormat,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, ReaderError, StoragePlugin, Writer, WriterError
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from .atomic import atomic_write_text
from .contract import TF_MSGTYPE, TF_STATIC_TOPIC
from .convert import ns_to_stamp, stamp_to_ns
from .errors import BagError
from .mcapfile import (
    McapCorruption,
    McapProblem,
    McapScan,
    McapStorage,
    jazzy_metadata,
    merged_messages,
    scan,
    verify,
    zstd,
)
from .transforms import make_transform, matrix_to_quat, quat_to_matrix

CHECKSUM_FILE = "SHA256SUMS"
_STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
_ZERO = QosTime(0, 0)  # rmw "unspecified": the player uses its defaults for deadline, lifespan and lease


def offered_qos(latched: bool, reliable: bool = True) -> Qos:
    """The offered QoS recorded for a topic: transient-local keep-last 1 when latched (players re-latch it), else
    volatile keep-last 10; reliable unless ``reliable`` is false."""
    return Qos(QosHistory.KEEP_LAST, 1 if latched else 10,
               QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
               _ZERO, _ZERO, QosLiveliness.AUTOMATIC, _ZERO, False)


_TYPESTORE: Any = None
_CLASS_CACHE: dict[str, type | None] = {}


def typestore() -> Any:
    """The shared rosbags typestore (ROS 2 Jazzy) used for message definitions and non-rclpy types."""
    global _TYPESTORE
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def msgtype_of(msg: Any) -> str:
    """ROS 2 type name (``pkg/msg/Name``) of an rclpy message or a rosbags dataclass message."""
    name = getattr(msg, "__msgtype__", None)
    if isinstance(name, str):
        return name
    module = type(msg).__module__.split(".")
    if len(module) < 2 or module[1] != "msg":
        raise BagError(f"{type(msg).__qualname__} from module {type(msg).__module__} is not a ROS 2 message")
    return f"{module[0]}/msg/{type(msg).__name__}"


def rclpy_class(msgtype: str) -> type | None:
    """The rclpy message class for ``pkg/msg/Name``, or None when no Python package provides it."""
    if msgtype not in _CLASS_CACHE:
        parts = msgtype.split("/")
        cls = None
        if len(parts) == 3:
            try:
                cls = getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2], None)
            except ImportError:
                cls = None
        _CLASS_CACHE[msgtype] = cls
    return _CLASS_CACHE[msgtype]


def _to_rosbags_value(value: Any, ftype: str, store: Any) -> Any:
    """One rclpy field value -> the value a rosbags dataclass expects (messages recursively, arrays as numpy)."""
    if ftype == "octet":
        return value[0] if isinstance(value, bytes) else int(value)
    if ftype.startswith(("sequence<octet", "octet[")):
        raw = b"".join(value) if isinstance(value, (list, tuple)) else bytes(value)
        return np.frombuffer(raw, dtype=np.uint8)
    if hasattr(value, "get_fields_and_field_types"):
        return to_rosbags(value, store)
    if isinstance(value, (array.array, np.ndarray)):
        return np.asarray(value)
    if isinstance(value, list) and value and hasattr(value[0], "get_fields_and_field_types"):
        return [to_rosbags(v, store) for v in value]
    return value


def to_rosbags(msg: Any, store: Any = None) -> Any:
    """An rclpy message -> the equivalent rosbags dataclass (for deterministic CDR bytes, see
    :meth:`BagWriter.write`)."""
    store = typestore() if store is None else store
    cls = store.types[msgtype_of(msg)]
    return cls(**{name: _to_rosbags_value(getattr(msg, name), ftype, store)
                  for name, ftype in msg.get_fields_and_field_types().items()})


def serialize(msg: Any) -> bytes:
    """CDR bytes of an rclpy or rosbags message, serialized by rosbags so that alignment padding is zero.

    rclpy's serializer leaves padding bytes uninitialized, so the same message can give different bytes; rosbags
    writes zeros, which makes bags reproducible to the bit.  Types rosbags cannot represent fall back to rclpy.
    """
    msgtype = msgtype_of(msg)
    store = typestore()
    if msgtype not in store.fielddefs:
        raise BagError(f"unknown message type {msgtype}: not in the ROS 2 Jazzy typestore")
    if hasattr(msg, "__msgtype__"):
        return bytes(store.serialize_cdr(msg, msgtype))
    try:
        return bytes(store.serialize_cdr(to_rosbags(msg, store), msgtype))
    except (TypeError, ValueError, KeyError, AttributeError, struct.error):
        return bytes(serialize_message(msg))


def sha256_file(path: Path) -> str:
    """Hex SHA-256 of one file, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write_checksums(bag_dir: str | os.PathLike[str]) -> Path:
    """Write ``<bag_dir>/SHA256SUMS`` (``sha256sum`` format, sorted) over every other file in the bag directory."""
    root = Path(bag_dir)
    if not root.is_dir():
        raise BagError(f"bag directory {root} does not exist")
    files = sorted(p for p in root.iterdir() if p.is_file() and p.name != CHECKSUM_FILE)
    text = "".join(f"{sha256_file(p)}  {p.name}\n" for p in files)
    return atomic_write_text(root / CHECKSUM_FILE, text, overwrite=True)


def verify_checksums(bag_dir: str | os.PathLike[str]) -> None:
    """Check every file listed in ``<bag_dir>/SHA256SUMS``; :class:`BagError` names a missing or mismatching file."""
    root = Path(bag_dir)
    sums = root / CHECKSUM_FILE
    if not sums.is_file():
        raise BagError(f"{root}: no {CHECKSUM_FILE} to verify")
    for lineno, line in enumerate(sums.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip():
            continue
        digest, sep, name = line.partition("  ")
        if not sep or len(digest) != 64 or "/" in name or name in ("", ".", ".."):
            raise BagError(f"{sums}: line {lineno} is not '<sha256>  <file name>': {line!r}")
        path = root / name
        if not path.is_file():
            raise BagError(f"{root}: file {name} listed in {CHECKSUM_FILE} is missing")
        actual = sha256_file(path)
        if actual != digest:
            raise BagError(f"{root}: checksum mismatch for {name}: expected {digest}, got {actual}")


#: ``custom_data`` entry of ``metadata.yaml`` that marks a bag written by this project's writers
PROJECT_MARKER = ("hand_msgs_py", "bag")


def project_bag_problem(path: str | os.PathLike[str]) -> str | None:
    """None when ``path`` is recognisably a bag of this project (safe to replace), else why it is not.

    Recognised: a directory with a rosbag2 ``metadata.yaml`` that carries :data:`PROJECT_MARKER` or whose files
    are listed in a ``SHA256SUMS`` sidecar, holding nothing but its storage files, the metadata, the sidecar and a
    recorder's ``.partial`` segment; or a directory left by a recorder that crashed before its first segment
    (only ``.partial``).  Anything else -- a file, a link, a foreign directory -- is not replaced.
    """
    p = Path(path)
    if p.is_symlink():
        return "it is a symbolic link"
    if not p.is_dir():
        return "it is not a bag directory"
    names = {x.name for x in p.iterdir()}
    allowed = {"metadata.yaml", CHECKSUM_FILE, ".partial", ".metadata.yaml.tmp"}
    if not (p / "metadata.yaml").is_file():
        return None if names <= {".partial"} else "it has no rosbag2 metadata.yaml"
    try:
        meta = yaml.safe_load((p / "metadata.yaml").read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
        files = {Path(str(f)).name for f in meta["relative_file_paths"]}
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        return f"its metadata.yaml is not rosbag2 metadata ({exc})"
    foreign = sorted(names - allowed - files)
    if foreign:
        return f"it holds files that are not part of the bag: {foreign[:5]}"
    custom = meta.get("custom_data") or {}
    marked = isinstance(custom, dict) and custom.get(PROJECT_MARKER[0]) == PROJECT_MARKER[1]
    if not marked and CHECKSUM_FILE not in names:
        return f"it is a rosbag2 bag, but not one written by this project (no {CHECKSUM_FILE}, no marker)"
    return None


class _Rosbag2Writer(Writer):
    """rosbags' rosbag2 writer with this project's MCAP storage and ``ros_distro: jazzy`` in ``metadata.yaml``."""

    def close(self) -> None:
        """Close the storage and write ``metadata.yaml`` (see :class:`rosbags.rosbag2.Writer`)."""
        super().close()
        self.metapath.write_text(jazzy_metadata(self.metapath.read_text(encoding="utf-8")), encoding="utf-8")


def rosbag2_writer(path: str | os.PathLike[str], storage: str = "mcap", compression: str | None = None,
                   mcap_storage: type[McapStorage] = McapStorage) -> Writer:
    """An unopened rosbags writer for a new bag directory ``path``: MCAP through ``mcap_storage`` (CRCs, type
    hashes) or sqlite3; ``compression="zstd"`` compresses MCAP chunks, or each message in sqlite3."""
    if storage not in _STORAGES:
        raise BagError(f"unknown bag storage {storage!r}; expected one of {sorted(_STORAGES)}")
    writer = _Rosbag2Writer(Path(path), version=Writer.VERSION_LATEST, storage_plugin=_STORAGES[storage])
    writer.STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: mcap_storage}
    writer.set_custom_data(*PROJECT_MARKER)
    if compression == "zstd":
        mode = CompressionMode.STORAGE if storage == "mcap" else CompressionMode.MESSAGE
        writer.set_compression(mode, CompressionFormat.ZSTD)
    elif compression is not None:
        raise BagError(f"unknown bag compression {compression!r}; expected 'zstd' or None")
    return writer


def _fsync_tree(root: Path) -> None:
    """fsync every file in ``root`` and the directory itself, so a rename publishes complete data."""
    for p in root.iterdir():
        if p.is_file():
            with open(p, "rb") as fh:
                os.fsync(fh.fileno())
    fd = os.open(root, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class BagWriter:
    """Write a rosbag2 bag atomically: ``with BagWriter(path) as bag: bag.write(topic, msg, t_ns)``.

    Connections are registered on a topic's first message.  On a clean exit the bag is closed, the
    ``SHA256SUMS`` sidecar written and the temp directory renamed to ``path``; on an exception the temp
    directory is deleted and ``path`` is left untouched.
    """

    def __init__(self, path: str | os.PathLike[str], storage: str = "mcap", compression: str | None = "zstd",
                 overwrite: bool = False) -> None:
        """``overwrite`` replaces an existing bag at ``path`` only if it is one of this project's
        (:func:`project_bag_problem`); anything else there is refused."""
        if storage not in _STORAGES:
            raise BagError(f"unknown bag storage {storage!r}; expected one of {sorted(_STORAGES)}")
        if compression not in (None, "zstd"):
            raise BagError(f"unknown bag compression {compression!r}; expected 'zstd' or None")
        self.path = Path(path)
        self.storage = storage
        self.compression = compression
        self.overwrite = overwrite
        self._tmp_root: Path | None = None
        self._writer: Writer | None = None
        self._conns: dict[str, tuple[Connection, str, bool]] = {}

    def __enter__(self) -> BagWriter:
        self.open()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def open(self) -> None:
        """Create the temp bag directory next to the target and open the rosbags writer."""
        if self._writer is not None:
            raise BagError(f"bag {self.path} is already open")
        if self.path.exists() or self.path.is_symlink():
            if not self.overwrite:
                raise BagError(f"{self.path} already exists; pass overwrite=True to replace it")
            why = project_bag_problem(self.path)
            if why is not None:
                raise BagError(f"refusing to replace {self.path}: {why}")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp_root = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".partial",
                                               dir=self.path.parent))
        writer = rosbag2_writer(self._tmp_root / self.path.name, self.storage, self.compression)
        try:
            writer.open()
        except (WriterError, OSError) as exc:
            shutil.rmtree(self._tmp_root, ignore_errors=True)
            raise BagError(f"cannot open bag {self.path} for writing: {exc}") from exc
        self._writer = writer

    def _connection(self, topic: str, msgtype: str, latched: bool) -> Connection:
        """The connection for ``topic``, registered on first use; a change of type or latching is an error."""
        if self._writer is None:
            raise BagError(f"bag {self.path} is not open for writing")
        known = self._conns.get(topic)
        if known is not None:
            conn, kt, kl = known
            if kt != msgtype or kl != latched:
                raise BagError(f"topic {topic} was registered as {kt} (latched={kl}), "
                               f"cannot write {msgtype} (latched={latched})")
            return conn
        store = typestore()
        if msgtype not in store.fielddefs:
            raise BagError(f"unknown message type {msgtype} for topic {topic}: not in the ROS 2 Jazzy typestore")
        conn = self._writer.add_connection(topic, msgtype, typestore=store, offered_qos_profiles=[offered_qos(latched)])
        self._conns[topic] = (conn, msgtype, latched)
        return conn

    def write(self, topic: str, msg: Any, t_ns: int, latched: bool = False) -> None:
        """Serialize ``msg`` (rclpy message or rosbags dataclass) with :func:`serialize`; append it at ``t_ns``."""
        self.write_raw(topic, msgtype_of(msg), serialize(msg), t_ns, latched)

    def write_raw(self, topic: str, msgtype: str, data: bytes | memoryview, t_ns: int, latched: bool = False) -> None:
        """Append already CDR-serialized ``data`` of type ``msgtype`` (pass-through from another bag)."""
        if int(t_ns) < 0:
            raise BagError(f"log time must be >= 0 ns, got {t_ns} on {topic}")
        conn = self._connection(topic, msgtype, latched)
        assert self._writer is not None
        self._writer.write(conn, int(t_ns), data)

    def write_tf_static(self, transforms: Sequence[tuple[str, str, ArrayLike, int]], t_ns: int | None = None) -> None:
        """Write one latched ``/tf_static`` TFMessage of ``(parent, child, T_parent_child 4x4, stamp_ns)`` entries.

        The log time defaults to the earliest stamp so a player latches the frames before any other message.
        """
        if not transforms:
            raise BagError("write_tf_static needs at least one transform")
        store = typestore()
        tfm = store.types[TF_MSGTYPE]
        ts = store.types["geometry_msgs/msg/TransformStamped"]
        hdr = store.types["std_msgs/msg/Header"]
        tm = store.types["builtin_interfaces/msg/Time"]
        tr = store.types["geometry_msgs/msg/Transform"]
        v3 = store.types["geometry_msgs/msg/Vector3"]
        qt = store.types["geometry_msgs/msg/Quaternion"]
        items = []
        for parent, child, mat, stamp in transforms:
            m = np.asarray(mat, dtype=float)
            if m.shape != (4, 4) or not np.all(np.isfinite(m)):
                raise BagError(f"tf_static {parent}->{child}: transform must be a finite 4x4 matrix, got {m.shape}")
            q = matrix_to_quat(m[:3, :3])
            st = ns_to_stamp(int(stamp))
            items.append(ts(header=hdr(stamp=tm(sec=st.sec, nanosec=st.nanosec), frame_id=str(parent)),
                            child_frame_id=str(child),
                            transform=tr(translation=v3(x=float(m[0, 3]), y=float(m[1, 3]), z=float(m[2, 3])),
                                         rotation=qt(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])))))
        when = min(int(s) for *_, s in transforms) if t_ns is None else int(t_ns)
        self.write(TF_STATIC_TOPIC, tfm(transforms=items), when, latched=True)

    def close(self) -> None:
        """Finish the bag, write ``SHA256SUMS`` and rename it to the target path."""
        if self._writer is None or self._tmp_root is None:
            raise BagError(f"bag {self.path} is not open")
        writer, self._writer = self._writer, None
        tmp_bag = self._tmp_root / self.path.name
        try:
            writer.close()
            write_checksums(tmp_bag)
            _fsync_tree(tmp_bag)
            if self.path.exists():
                if not self.overwrite:
                    raise BagError(f"{self.path} appeared while writing; not replacing it")
                trash = self._tmp_root / ".replaced"
                os.replace(self.path, trash)
            os.replace(tmp_bag, self.path)
        except BaseException as exc:
            shutil.rmtree(self._tmp_root, ignore_errors=True)
            self._tmp_root = None
            if isinstance(exc, (WriterError, OSError)):
                raise BagError(f"cannot finish bag {self.path}: {exc}") from exc
            raise
        shutil.rmtree(self._tmp_root, ignore_errors=True)
        self._tmp_root = None

    def abort(self) -> None:
        """Drop the partial bag: nothing appears at the target path."""
        writer, self._writer = self._writer, None
        if writer is not None:
            try:
                writer.abort()
            except Exception:  # noqa: BLE001 - the partial bag is deleted below regardless
                pass
        if self._tmp_root is not None:
            shutil.rmtree(self._tmp_root, ignore_errors=True)
            self._tmp_root = None


class BagReader:
    """Read a rosbag2 bag directory: ``with BagReader(path) as bag: for topic, msgtype, t_ns, msg in bag.messages()``.

    Messages come back as rclpy messages where a Python package provides the type, else as rosbags dataclasses
    (for example ``tf2_msgs/msg/TFMessage``).  ``verify`` checks ``SHA256SUMS`` when the bag has one and otherwise
    every CRC of its MCAP files (:attr:`integrity` says which held).  ``skip_corrupt`` leaves out corrupt MCAP
    chunks instead of refusing the bag; each is listed in :attr:`skipped` and passed to ``on_skip``.  A latched
    message repeated at the start of each file of a split recording is yielded once.
    """

    def __init__(self, path: str | os.PathLike[str], verify: bool = True, skip_corrupt: bool = False,
                 on_skip: Callable[[McapProblem], None] | None = None) -> None:
        self.path = Path(path)
        self.verify = verify
        self.skip_corrupt = skip_corrupt
        self.on_skip = on_skip
        self._reader: Reader | None = None
        self._conns: dict[str, Connection] = {}
        self._scans: list[McapScan] | None = None
        self._bad: set[tuple[Path, int]] = set()
        #: corrupt chunks left out (``skip_corrupt``), in the order they were found
        self.skipped: list[McapProblem] = []
        #: "sha256" (SHA256SUMS held), "crc" (every MCAP CRC held), or "unchecked" (no checksum to check)
        self.integrity = "unchecked"

    def __enter__(self) -> BagReader:
        self.open()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def _metadata(self) -> dict[str, Any]:
        try:
            info = yaml.safe_load((self.path / "metadata.yaml").read_text(encoding="utf-8"))
            meta = info["rosbag2_bagfile_information"]
            _ = [str(x) for x in meta["relative_file_paths"]]
        except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
            raise BagError(f"bag {self.path}: metadata.yaml is not rosbag2 metadata: {exc}") from None
        return dict(meta)

    def _skip(self, problem: McapProblem) -> bool:
        if not self.skip_corrupt or problem.chunk is None:
            return False
        key = (problem.chunk.path, problem.chunk.offset)
        if key not in self._bad:
            self._bad.add(key)
            self.skipped.append(problem)
            if self.on_skip is not None:
                self.on_skip(problem)
        return True

    def _check_mcap(self, files: list[Path], full: bool) -> None:
        """Scan (``full``: CRC-check) every MCAP file; refuse the bag on a problem that cannot be skipped."""
        scans = []
        all_crcs = True
        for f in files:
            if full:
                sc, problems = verify(f)
                if not sc.complete and not problems:
                    problems = [McapProblem(f, None, "file is cut short (no summary and footer)")]
            else:
                sc = scan(f)
                problems = list(sc.problems)
            for prob in problems:
                if not self._skip(prob):
                    hint = " (pass --skip-corrupt to play the rest)" if prob.chunk is not None else ""
                    raise BagError(f"bag {self.path} is corrupt or truncated: {prob}{hint}")
            all_crcs = all_crcs and sc.has_crcs
            scans.append(sc)
        self._scans = scans
        if full and all_crcs and not self.skipped:
            self.integrity = "crc"

    def open(self) -> None:
        """Validate the directory (metadata, leftover WAL, checksums or CRCs) and open it."""
        p = self.path
        if not p.exists():
            raise BagError(f"bag {p} does not exist")
        if not p.is_dir():
            raise BagError(f"bag {p} is not a directory (expected a rosbag2 bag directory with metadata.yaml)")
        if not (p / "metadata.yaml").is_file():
            raise BagError(f"bag {p} has no metadata.yaml (not a rosbag2 bag, or recording did not finish)")
        wal = sorted(x.name for x in p.iterdir() if x.name.endswith(("-wal", "-journal")) and x.stat().st_size > 0)
        if wal:
            raise BagError(f"bag {p} has a leftover sqlite journal {wal}: the recorder did not shut down cleanly "
                           "and the database is not checkpointed (open it once with sqlite3 to recover)")
        meta = self._metadata()
        mcap = meta.get("storage_identifier") == "mcap" and (meta.get("compression_mode") or "") != "file"
        files = [p / Path(str(x)).name for x in meta["relative_file_paths"]]
        missing = [f.name for f in files if not f.is_file()]
        if missing:
            raise BagError(f"bag {p}: storage file(s) {missing} listed in metadata.yaml are missing")
        full = False
        if self.verify and (p / CHECKSUM_FILE).is_file():
            try:
                verify_checksums(p)
                self.integrity = "sha256"
            except BagError:
                if not (self.skip_corrupt and mcap):
                    raise
                full = True          # locate the damage chunk by chunk
        elif self.verify:
            full = True
        self._scans = None
        if mcap:
            self._check_mcap(files, full)
        reader = Reader(p)
        try:
            reader.open()
        except (ReaderError, OSError, ValueError, KeyError, EOFError, struct.error, zstd.ZstdError) as exc:
            raise BagError(f"cannot open bag {p} (corrupt or truncated storage file?): {exc}") from exc
        self._reader = reader
        self._conns = {}
        for c in reader.connections:
            if c.topic in self._conns and self._conns[c.topic].msgtype != c.msgtype:
                reader.close()
                self._reader = None
                raise BagError(f"bag {p}: topic {c.topic} has two types, {self._conns[c.topic].msgtype} "
                               f"and {c.msgtype}")
            self._conns.setdefault(c.topic, c)

    def close(self) -> None:
        """Close the underlying reader (idempotent)."""
        reader, self._reader = self._reader, None
        if reader is not None:
            reader.close()

    def _open_reader(self) -> Reader:
        if self._reader is None:
            raise BagError(f"bag {self.path} is not open")
        return self._reader

    @property
    def topics(self) -> dict[str, str]:
        """Topic name -> message type name."""
        self._open_reader()
        return {t: c.msgtype for t, c in self._conns.items()}

    @property
    def message_counts(self) -> dict[str, int]:
        """Topic name -> number of messages."""
        reader = self._open_reader()
        counts: dict[str, int] = {}
        for c in reader.connections:
            counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
        return counts

    @property
    def latched_topics(self) -> frozenset[str]:
        """Topics recorded with a transient-local offered QoS (players must latch them)."""
        reader = self._open_reader()
        return frozenset(c.topic for c in reader.connections
                         if any(q.durability == QosDurability.TRANSIENT_LOCAL
                                for q in getattr(c.ext, "offered_qos_profiles", [])))

    @property
    def start_ns(self) -> int:
        """Log time of the first message (0 for an empty bag)."""
        reader = self._open_reader()
        return int(reader.start_time) if reader.message_count else 0

    @property
    def end_ns(self) -> int:
        """Log time of the last message (0 for an empty bag)."""
        reader = self._open_reader()
        return int(reader.end_time) - 1 if reader.message_count else 0

    @property
    def duration_ns(self) -> int:
        """Last minus first message log time."""
        return self.end_ns - self.start_ns

    def _select(self, topics: Iterable[str] | None) -> list[Connection]:
        reader = self._open_reader()
        if topics is None:
            return list(reader.connections)
        wanted = set(topics)
        missing = sorted(wanted - set(self._conns))
        if missing:
            raise BagError(f"bag {self.path} has no topic(s) {missing}; it has {sorted(self._conns)}")
        return [c for c in reader.connections if c.topic in wanted]

    def raw_messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                     stop_ns: int | None = None) -> Iterator[tuple[str, str, int, bytes]]:
        """Yield ``(topic, msgtype, t_ns, cdr_bytes)`` in log-time order, ``start_ns <= t < stop_ns``."""
        conns = self._select(topics)
        if not conns:
            return
        reader = self._open_reader()
        latched = self.latched_topics
        last: dict[str, tuple[int, bytes]] = {}
        try:
            if self._scans is not None:
                wanted = {c.topic for c in conns}
                source: Iterator[tuple[str, str, int, bytes]] = merged_messages(
                    self._scans, start_ns, stop_ns, wanted, self._skip, check_crc=self.integrity != "sha256")
            else:
                source = ((c.topic, c.msgtype, int(t), bytes(d))
                          for c, t, d in reader.messages(connections=conns, start=start_ns, stop=stop_ns))
            for topic, msgtype, t, data in source:
                if topic in latched:
                    if last.get(topic) == (t, data):
                        continue       # the same latched message repeated at the start of the next split file
                    last[topic] = (t, data)
                yield topic, msgtype, t, data
        except McapCorruption as exc:
            hint = " (pass --skip-corrupt to play the rest)" if exc.problem.chunk is not None else ""
            raise BagError(f"bag {self.path} is corrupt or truncated: {exc.problem}{hint}") from None
        except (ReaderError, OSError, ValueError, KeyError, EOFError, struct.error, zstd.ZstdError) as exc:
            raise BagError(f"bag {self.path} is corrupt or truncated: {exc}") from None

    def _decoder(self, conn: Connection) -> Any:
        """A function CDR bytes -> message for ``conn``'s type; :class:`BagError` if the type is unknown."""
        cls = rclpy_class(conn.msgtype)
        if cls is not None:
            return lambda data: deserialize_message(data, cls)
        store = typestore()
        if conn.msgtype not in store.fielddefs:
            if conn.msgdef.format == MessageDefinitionFormat.MSG and conn.msgdef.data:
                try:
                    store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
                except Exception as exc:
                    raise BagError(f"bag {self.path}: topic {conn.topic} has unknown message type "
                                   f"{conn.msgtype} and its stored definition does not parse: {exc}") from exc
            else:
                raise BagError(f"bag {self.path}: topic {conn.topic} has unknown message type {conn.msgtype} "
                               "(no rclpy package, not in the Jazzy typestore, no definition in the bag)")
        return lambda data: store.deserialize_cdr(data, conn.msgtype)

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                 stop_ns: int | None = None) -> Iterator[tuple[str, str, int, Any]]:
        """Yield ``(topic, msgtype, t_ns, msg)`` in log-time order with ``msg`` deserialized."""
        decoders = {c.topic: self._decoder(c) for c in self._select(topics)}
        for topic, msgtype, t, data in self.raw_messages(topics, start_ns, stop_ns):
            try:
                msg = decoders[topic](data)
            except BagError:
                raise
            except Exception as exc:
                raise BagError(f"bag {self.path}: cannot deserialize {msgtype} on {topic} at {t} ns: {exc}") from exc
            yield topic, msgtype, t, msg


def tf_message_transforms(msg: Any) -> list[tuple[str, str, np.ndarray, int]]:
    """A TFMessage (rosbags dataclass or rclpy) -> ``[(parent, child, T_parent_child 4x4, stamp_ns)]``."""
    out = []
    for t in msg.transforms:
        r, p = t.transform.rotation, t.transform.translation
        mat = make_transform(quat_to_matrix(np.array([r.x, r.y, r.z, r.w], dtype=float)), np.array([p.x, p.y, p.z]))
        out.append((str(t.header.frame_id), str(t.child_frame_id), mat, stamp_to_ns(t.header.stamp)))
    return out
