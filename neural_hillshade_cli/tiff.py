"""A Cloud-Optimized GeoTIFF put together from tiles already compressed: their bytes are copied, never
decoded, into the layout GDAL's COG driver writes (its "ghost" header, every IFD before the data, the
smallest overview's tiles first and the full resolution's last, each tile led by its size and trailed
by its last 4 bytes), so that GDAL reads it as LAYOUT=COG and its validator passes it.

The tags that describe the raster (georeference, metadata, nodata, ...) are read from a GeoTIFF that
GDAL wrote with them, the template; this module only knows the TIFF format, not GDAL's tags.
"""
import struct

import numpy as np

CLASSIC, BIG = 42, 43
SIZES = {1: 1, 2: 1, 3: 2, 4: 4, 5: 8, 7: 1, 11: 4, 12: 8, 16: 8, 17: 8, 18: 8}
SHORT, LONG, LONG8 = 3, 4, 16
NEW_SUBFILE_TYPE, WIDTH, LENGTH, TILE_WIDTH, TILE_LENGTH, TILE_OFFSETS, TILE_BYTE_COUNTS = \
    254, 256, 257, 322, 323, 324, 325
REDUCED = 1   # NewSubfileType of an overview
CLASSIC_LIMIT = 2 ** 32 - 2 ** 26   # bytes of tiles beyond which the file is a BigTIFF (the IFDs fit in the rest)
# the tags that give a tiled image its structure: written for each level, never copied from the template
STRUCTURE = {NEW_SUBFILE_TYPE, WIDTH, LENGTH, TILE_WIDTH, TILE_LENGTH, TILE_OFFSETS, TILE_BYTE_COUNTS}
# GDAL's own reading of the layout (gtiffdataset_write.cpp): the text it writes after the header
GHOST = ("LAYOUT=IFDS_BEFORE_DATA\nBLOCK_ORDER=ROW_MAJOR\nBLOCK_LEADER=SIZE_AS_UINT4\n"
         "BLOCK_TRAILER=LAST_4_BYTES_REPEATED\nKNOWN_INCOMPATIBLE_EDITION=NO\n ")
GHOST = f"GDAL_STRUCTURAL_METADATA_SIZE={len(GHOST):06d} bytes\n{GHOST}".encode("ascii")


def read_ifds(path):
    """The IFDs of a little-endian TIFF or BigTIFF: [{tag: (type, count, raw value bytes)}]."""
    with open(path, "rb") as file:
        head = file.read(16)
        if head[:2] != b"II":
            raise ValueError(f"{path} is not a little-endian TIFF")
        version = struct.unpack_from("<H", head, 2)[0]
        offset_format, count_format, entry_size = ("<Q", "<Q", 20) if version == BIG else ("<I", "<H", 12)
        offset = struct.unpack_from(offset_format, head, 8 if version == BIG else 4)[0]
        ifds = []
        while offset:
            file.seek(offset)
            count_size = struct.calcsize(count_format)
            count = struct.unpack(count_format, file.read(count_size))[0]
            entries = file.read(count * entry_size)
            tags = {}
            for index in range(count):
                entry = entries[index * entry_size:(index + 1) * entry_size]
                tag, kind = struct.unpack_from("<HH", entry)
                number = struct.unpack_from(offset_format if version == BIG else "<I", entry, 4)[0]
                inline = entry[12:] if version == BIG else entry[8:]
                size = SIZES[kind] * number
                if size <= len(inline):
                    raw = inline[:size]
                else:
                    here = file.tell()
                    file.seek(struct.unpack(offset_format, inline)[0])
                    raw = file.read(size)
                    file.seek(here)
                tags[tag] = (kind, number, raw)
            ifds.append(tags)
            offset = struct.unpack(offset_format, file.read(struct.calcsize(offset_format)))[0]
        return ifds


def values(tag):
    """The numbers of a tag read by read_ifds, as an array."""
    kind, number, raw = tag
    return np.frombuffer(raw, "<" + {3: "u2", 4: "u4", 16: "u8"}[kind], number)


def tile_spans(path):
    """(offsets, byte counts) of the tiles of a TIFF's first image, row by row, and its tile size."""
    tags = read_ifds(path)[0]
    size = int(values(tags[TILE_WIDTH])[0]), int(values(tags[TILE_LENGTH])[0])
    return values(tags[TILE_OFFSETS]).astype(np.int64), values(tags[TILE_BYTE_COUNTS]).astype(np.int64), size


class _Format:
    """Classic TIFF or BigTIFF: the sizes of what an IFD holds."""

    def __init__(self, big):
        self.big = big
        self.header = struct.pack("<2sHHHQ", b"II", BIG, 8, 0, 0) if big else struct.pack("<2sHI", b"II", CLASSIC, 0)
        self.offset, self.count, self.entry, self.inline = ("<Q", "<Q", 20, 8) if big else ("<I", "<H", 12, 4)
        self.offset_type = LONG8 if big else LONG

    def ifd_size(self, tags):
        """Bytes of an IFD and of its values that do not fit in their entries (each on an even byte)."""
        outside = sum(len(raw) + len(raw) % 2 for _, _, raw in tags.values() if len(raw) > self.inline)
        return struct.calcsize(self.count) + self.entry * len(tags) + struct.calcsize(self.offset) + outside

    def ifd(self, tags, at, following):
        """An IFD written at byte `at`, its values after it, pointing at the next IFD at `following` (0: none)."""
        ordered = sorted(tags.items())
        values_at = at + struct.calcsize(self.count) + self.entry * len(ordered) + struct.calcsize(self.offset)
        entries, outside = [struct.pack(self.count, len(ordered))], []
        for tag, (kind, number, raw) in ordered:
            entry = struct.pack("<HH", tag, kind) + struct.pack("<Q" if self.big else "<I", number)
            if len(raw) <= self.inline:
                entry += raw.ljust(self.inline, b"\0")
            else:
                entry += struct.pack(self.offset, values_at)
                outside.append(raw + b"\0" * (len(raw) % 2))
                values_at += len(outside[-1])
            entries.append(entry)
        entries.append(struct.pack(self.offset, following))
        return b"".join(entries + outside)


def _numbers(kind, numbers):
    numbers = np.asarray(numbers, "<" + {3: "u2", 4: "u4", 16: "u8"}[kind])
    return kind, int(numbers.size), numbers.tobytes()


def _level_tags(fmt, width, height, tile, offsets, counts, overview):
    tags = {WIDTH: _numbers(LONG, [width]), LENGTH: _numbers(LONG, [height]), TILE_WIDTH: _numbers(SHORT, [tile]),
            TILE_LENGTH: _numbers(SHORT, [tile]), TILE_OFFSETS: _numbers(fmt.offset_type, offsets),
            TILE_BYTE_COUNTS: _numbers(fmt.offset_type if fmt.big else LONG, counts)}
    if overview:
        tags[NEW_SUBFILE_TYPE] = _numbers(LONG, [REDUCED])
    return tags


def write_cog(path, main_tags, overview_tags, levels, tile, progress=lambda fraction: None):
    """Write a COG at `path`: levels[0] is the full resolution, then each overview, halving; a level is
    (width, height, tiles), its tiles row by row as (file, offset, byte count) of their compressed bytes,
    copied as they are. main_tags and overview_tags: the tags besides the structure (read_ifds)."""
    payload = sum(int(count) + 8 for _, _, tiles in levels for _, _, count in tiles)
    fmt = _Format(big=payload > CLASSIC_LIMIT)
    # where each tile's bytes go: the smallest overview first, the full resolution last
    position = len(fmt.header) + len(GHOST)
    position += position % 2
    first_ifd = position
    dummy = [_level_tags(fmt, w, h, tile, [0] * len(t), [0] * len(t), index > 0) for index, (w, h, t) in enumerate(levels)]
    tags = [{**(main_tags if index == 0 else overview_tags), **extra} for index, extra in enumerate(dummy)]
    position += sum(fmt.ifd_size(level) for level in tags)
    offsets = [None] * len(levels)
    for index in range(len(levels) - 1, -1, -1):
        offsets[index] = []
        for _, _, count in levels[index][2]:
            offsets[index].append(position + 4)
            position += int(count) + 8
    for index, (width, height, tiles) in enumerate(levels):
        tags[index].update(_level_tags(fmt, width, height, tile, offsets[index], [c for _, _, c in tiles], index > 0))
    with open(path, "wb") as out:
        header = bytearray(fmt.header)
        struct.pack_into(fmt.offset, header, 8 if fmt.big else 4, first_ifd)
        out.write(bytes(header) + GHOST + b"\0" * (first_ifd - len(header) - len(GHOST)))
        at = first_ifd
        for index, level in enumerate(tags):
            following = at + fmt.ifd_size(level) if index + 1 < len(tags) else 0
            out.write(fmt.ifd(level, at, following))
            at = following
        _copy_tiles(out, levels, payload, progress)


def _copy_tiles(out, levels, payload, progress):
    """Each tile led by its byte count and trailed by its last 4 bytes, as GDAL's COG writes them."""
    files, done = {}, 0
    try:
        for _, _, tiles in levels[::-1]:
            for source, offset, count in tiles:
                if source not in files:
                    files[source] = open(source, "rb")
                files[source].seek(offset)
                data = files[source].read(count)
                if len(data) != count:
                    raise OSError(f"{source} ends before its tile at byte {offset}")
                out.write(struct.pack("<I", count) + data + data[-4:])
                done += count + 8
                progress(done / payload)
    finally:
        for file in files.values():
            file.close()
