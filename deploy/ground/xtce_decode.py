#!/usr/bin/env python3
"""An independent reader of tm.ccsds: the packet layout comes from the XTCE file only.

    python3 xtce_decode.py fluxpin.xtce.xml tm.ccsds CONTAINER [FIELD ...]

Reads the SequenceContainer CONTAINER of the XTCE 1.2 file (its ParameterRefEntry list,
each parameter's encoding size and kind, and the APID in its BaseContainer's
RestrictionCriteria), builds a ccsdspy FixedLength packet from it, splits tm.ccsds by
APID with ccsdspy, checks every packet's CRC-16/CCITT-FALSE with binascii.crc_hqx, and
prints one JSON object per packet: integers as numbers, floats as the hex of their
IEEE-754 binary64 bits (so that a comparison is exact), text as strings. Nothing of the
Rust code is used. Exit 1 with one line when the file or the database is wrong.
"""
import binascii
import io
import json
import struct
import sys
import xml.etree.ElementTree as ET

NS = {"x": "http://www.omg.org/spec/XTCE/20180204"}


def die(msg):
    print(f"xtce_decode: {msg}", file=sys.stderr)
    sys.exit(1)


def layout(xtce_path, container):
    root = ET.parse(xtce_path).getroot()
    tm = root.find("x:TelemetryMetaData", NS)
    types = {}
    for t in tm.find("x:ParameterTypeSet", NS):
        kind = t.tag.split("}")[1]
        enc = t.find("x:IntegerDataEncoding", NS)
        if enc is None:
            enc = t.find("x:FloatDataEncoding", NS)
        if enc is not None:
            bits = int(enc.get("sizeInBits"))
        else:
            fixed = t.find("x:StringDataEncoding/x:SizeInBits/x:Fixed/x:FixedValue", NS)
            bits = int(fixed.text)
        types[t.get("name")] = (kind, bits)
    params = {p.get("name"): p.get("parameterTypeRef") for p in tm.find("x:ParameterSet", NS)}
    cont = None
    for c in tm.find("x:ContainerSet", NS):
        if c.get("name") == container:
            cont = c
    if cont is None:
        die(f"no SequenceContainer {container!r} in {xtce_path}")
    cmp = cont.find("x:BaseContainer/x:RestrictionCriteria/x:Comparison", NS)
    if cmp is None or cmp.get("parameterRef") != "ccsds_apid" or cmp.get("comparisonOperator") != "==":
        die(f"{container}: its BaseContainer does not restrict ccsds_apid with ==")
    apid = int(cmp.get("value"))
    fields = []
    for e in cont.find("x:EntryList", NS):
        name = e.get("parameterRef")
        kind, bits = types[params[name]]
        fields.append((name, kind, bits))
    return apid, fields


def main():
    if len(sys.argv) < 4:
        die("usage: xtce_decode.py XTCE TM_CCSDS CONTAINER [FIELD ...]")
    xtce, tm_path, container = sys.argv[1:4]
    want = sys.argv[4:]
    import ccsdspy
    from ccsdspy.utils import split_by_apid

    apid, fields = layout(xtce, container)
    pfields = []
    for name, kind, bits in fields:
        if kind.startswith("Float"):
            dt = "float"
        elif kind.startswith("String"):
            dt = "str"
        else:
            dt = "uint"
        pfields.append(ccsdspy.PacketField(name=name, data_type=dt, bit_length=bits))
    total = 6 + sum(b for _, _, b in fields) // 8
    with open(tm_path, "rb") as f:
        raw = f.read()
    streams = split_by_apid(io.BytesIO(raw))
    if apid not in streams:
        die(f"{tm_path}: no packet with APID {apid} ({container})")
    data = streams[apid].getvalue()
    if len(data) % total:
        die(f"{tm_path}: APID {apid} bytes ({len(data)}) are not a multiple of {total}")
    # The CRC over every preceding byte, checked independently of the fsw and of Yamcs.
    for i in range(0, len(data), total):
        p = data[i : i + total]
        if binascii.crc_hqx(p[:-2], 0xFFFF) != struct.unpack(">H", p[-2:])[0]:
            die(f"{tm_path}: {container} packet {i // total}: bad CRC")
    cols = ccsdspy.FixedLength(pfields).load(io.BytesIO(data), include_primary_header=True)
    n = len(cols["CCSDS_APID"])
    kinds = {name: kind for name, kind, _ in fields}
    names = want or [name for name, _, _ in fields]
    for k in range(n):
        row = {"ccsds_seq_count": int(cols["CCSDS_SEQUENCE_COUNT"][k])}
        for name in names:
            v = cols[name][k]
            if kinds[name].startswith("Float"):
                row[name] = struct.pack(">d", float(v)).hex()
            elif kinds[name].startswith("String"):
                row[name] = bytes(v).rstrip(b"\0").decode() if isinstance(v, (bytes, bytearray)) else str(v)
            else:
                row[name] = int(v)
        print(json.dumps(row))


if __name__ == "__main__":
    main()
