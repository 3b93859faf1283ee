#!/usr/bin/python3
"""The mill's PLC in the PLC bridge's tests, played by pymodbus (a Modbus implementation nobody
here wrote). Reads the register map as flatsight-hmi-bridge --print-register-map --json prints it,
and speaks Modbus to the bridge as a PLC would:

  poll       polls the profile block (in requests of at most 125 registers, in address order),
             prints one JSON line per new profile read whole (sequence_begin == sequence_end),
             then a summary line with the reads and the torn ones seen
  read       reads registers, prints {"ok", "exception", "registers"}
  write      writes registers (function 16), prints {"ok", "exception"}
  coil       writes one coil (function 5), prints {"ok", "exception"}
  strip      writes plc_strip_id, plc_width_mm, plc_thickness_mm, then plc_strip_commit
  serve      a Modbus TCP (or, with --device, RTU) server standing in for the PLC when the bridge is
             the client; prints a
             JSON line for every new profile block written whole into it and, at exit (SIGTERM),
             a summary with the torn states its memory ever held between two writes
  rtu-poll   like poll, over a serial line (Modbus RTU)

Every output line is JSON on stdout. Call it with /usr/bin/python3 (Debian's pymodbus).
"""
import argparse
import json
import signal
import struct
import sys
import threading
import time

from pymodbus.client import ModbusSerialClient, ModbusTcpClient


def load_map(path):
    with open(path) as f:
        fields = json.load(f)
    return {f["name"]: f for f in fields}


def word_pair(regs, order):
    hi, lo = (regs[0], regs[1]) if order == "ABCD" else (regs[1], regs[0])
    return (hi << 16) | lo


def decode_field(field, regs):
    """Values of one field from its registers."""
    t = field["type"]
    if t in ("uint16", "bits16"):
        return regs[0]
    if t == "int16":
        values = [struct.unpack(">h", struct.pack(">H", r))[0] * field["scale"] for r in regs]
        return values if field["elements"] > 1 else values[0]
    if t == "uint32":
        return word_pair(regs, field["word_order"])
    if t == "float32":
        values = []
        for i in range(field["elements"]):
            bits = word_pair(regs[2 * i:2 * i + 2], field["word_order"])
            values.append(struct.unpack(">f", struct.pack(">I", bits))[0])
        return values if field["elements"] > 1 else values[0]
    if t == "ascii":
        text = b"".join(struct.pack(">H", r) for r in regs)
        return text.split(b"\0", 1)[0].decode("ascii", "replace")
    raise ValueError("unknown type " + t)


def encode_field(field, value):
    t = field["type"]
    if t in ("uint16", "bits16"):
        return [int(value) & 0xFFFF]
    if t == "int16":
        return [struct.unpack(">H", struct.pack(">h", int(round(value / field["scale"]))))[0]]
    if t == "float32":
        bits = struct.unpack(">I", struct.pack(">f", float(value)))[0]
        hi, lo = bits >> 16, bits & 0xFFFF
        return [hi, lo] if field["word_order"] == "ABCD" else [lo, hi]
    if t == "ascii":
        data = value.encode("ascii")[:2 * field["count"]].ljust(2 * field["count"], b"\0")
        return [struct.unpack(">H", data[i:i + 2])[0] for i in range(0, len(data), 2)]
    raise ValueError("cannot encode " + t)


def block_span(fields):
    return fields["sequence_begin"]["address"], fields["sequence_end"]["address"] + 1


def decode_block(fields, regs, base):
    """The profile block as a dict, from registers starting at address `base`."""
    out = {}
    for name, f in fields.items():
        if not f["profile_block"]:
            continue
        a = f["address"] - base
        out[name] = decode_field(f, regs[a:a + f["count"]])
    out["zone_iunits"] = out["zone_iunits"][:out["zone_count"]]
    return out


def read_block(client, fields, unit):
    """One read of the block, in address order, in requests of at most 125 registers."""
    begin, end = block_span(fields)
    regs = []
    for a in range(begin, end, 125):
        n = min(125, end - a)
        try:
            rr = client.read_holding_registers(a, n, slave=unit)
        except Exception:  # connection lost: pymodbus raises instead of answering an error
            client.close()
            return None
        if rr.isError():
            return None
        regs.extend(rr.registers)
    return regs


def result(rr):
    if rr is None:
        return {"ok": False, "exception": None, "error": "no answer"}
    if rr.isError():
        code = getattr(rr, "exception_code", None)
        return {"ok": False, "exception": code, "error": str(rr)}
    return {"ok": True, "exception": None}


def tcp_client(args):
    source = (args.source, 0) if args.source else None
    client = ModbusTcpClient(args.host, port=args.port, source_address=source, timeout=2, retries=0)
    if not client.connect():
        print(json.dumps({"ok": False, "exception": None, "error": "cannot connect"}), flush=True)
        sys.exit(1)
    return client


def poll(client, args):
    fields = load_map(args.map)
    begin, _ = block_span(fields)
    hb = fields["heartbeat"]["address"]
    until = time.monotonic() + args.seconds
    stopped = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stopped.set())  # SIGTERM ends the poll with its summary
    last = None
    reads = torn = failures = 0
    heartbeats = []
    while time.monotonic() < until and not stopped.is_set():
        t0 = time.monotonic()
        regs = read_block(client, fields, args.unit)
        if regs is None:
            failures += 1
            time.sleep(args.period)
            try:
                client.connect()
            except Exception:
                pass
            continue
        reads += 1
        block = decode_block(fields, regs, begin)
        if block["sequence_begin"] != block["sequence_end"]:
            torn += 1
        elif block["sequence_begin"] != 0 and block["sequence_begin"] != last:
            last = block["sequence_begin"]
            block["seen_ns"] = time.monotonic_ns()
            print(json.dumps(block), flush=True)
        if args.heartbeat:
            try:
                rr = client.read_holding_registers(hb, 2, slave=args.unit)
                if not rr.isError():
                    heartbeats.append(rr.registers[0])
            except Exception:
                client.close()
        time.sleep(max(0.0, args.period - (time.monotonic() - t0)))
    summary = {"reads": reads, "torn": torn, "failures": failures}
    if args.heartbeat:
        summary["heartbeat_first"] = heartbeats[0] if heartbeats else None
        summary["heartbeat_last"] = heartbeats[-1] if heartbeats else None
    print(json.dumps({"summary": summary}), flush=True)


def cmd_read(args):
    client = tcp_client(args)
    rr = client.read_holding_registers(args.address, args.count, slave=args.unit)
    out = result(rr)
    out["registers"] = rr.registers if out["ok"] else []
    print(json.dumps(out), flush=True)


def cmd_write(args):
    client = tcp_client(args)
    values = [int(v, 0) for v in args.values.split(",")]
    print(json.dumps(result(client.write_registers(args.address, values, slave=args.unit))), flush=True)


def cmd_coil(args):
    client = tcp_client(args)
    print(json.dumps(result(client.write_coil(args.address, bool(args.value), slave=args.unit))), flush=True)


def cmd_strip(args):
    fields = load_map(args.map)
    client = tcp_client(args)
    for name, value in (("plc_strip_id", args.id), ("plc_width_mm", args.width),
                        ("plc_thickness_mm", args.thickness)):
        f = fields[name]
        out = result(client.write_registers(f["address"], encode_field(f, value), slave=args.unit))
        if not out["ok"]:
            print(json.dumps(out), flush=True)
            return
    f = fields["plc_strip_commit"]
    print(json.dumps(result(client.write_registers(f["address"], [args.commit], slave=args.unit))), flush=True)


def cmd_serve(args):
    """A PLC's memory: holding registers 0..4999 and coils 0..99, zero-based addresses."""
    from pymodbus.datastore import ModbusSequentialDataBlock, ModbusServerContext, ModbusSlaveContext
    from pymodbus.server import StartSerialServer, StartTcpServer
    from pymodbus.transaction import ModbusRtuFramer

    fields = load_map(args.map)
    begin, end = block_span(fields)
    state = {"writes": 0, "torn": 0, "last": None}
    lock = threading.Lock()

    class Memory(ModbusSequentialDataBlock):
        def setValues(self, address, values):
            super().setValues(address, values)
            with lock:
                state["writes"] += 1
                regs = super().getValues(begin, end - begin)
                block = decode_block(fields, regs, begin)
                if block["sequence_begin"] != block["sequence_end"]:
                    state["torn"] += 1
                elif block["sequence_begin"] != 0 and block["sequence_begin"] != state["last"]:
                    state["last"] = block["sequence_begin"]
                    block["seen_ns"] = time.monotonic_ns()
                    print(json.dumps(block), flush=True)

    memory = Memory(0, [0] * 5000)
    for item in args.set:
        address, value = item.split("=")
        memory.setValues(int(address, 0), [int(value, 0) & 0xFFFF])
    for item in args.set_strip or []:
        # ID,WIDTH,THICKNESS,COMMIT: the PLC's own command registers, read by the bridge.
        sid, width, thickness, commit = item.split(",")
        for name, value in (("plc_strip_id", sid), ("plc_width_mm", float(width)),
                            ("plc_thickness_mm", float(thickness)), ("plc_strip_commit", int(commit))):
            f = fields[name]
            memory.setValues(f["address"], encode_field(f, value))
    with lock:
        state["writes"] = 0
    slave = ModbusSlaveContext(hr=memory, ir=ModbusSequentialDataBlock(0, [0] * 5000),
                               co=ModbusSequentialDataBlock(0, [0] * 100),
                               di=ModbusSequentialDataBlock(0, [0] * 100), zero_mode=True)
    context = ModbusServerContext(slaves={args.unit: slave}, single=False)

    def stop(*_):
        with lock:
            print(json.dumps({"summary": {"writes": state["writes"], "torn": state["torn"]}}), flush=True)
        sys.stdout.flush()
        import os
        os._exit(0)

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    if args.device:
        print(json.dumps({"listening": args.device}), flush=True)
        StartSerialServer(context=context, framer=ModbusRtuFramer, port=args.device, baudrate=args.baud,
                          parity=args.parity, bytesize=8, stopbits=1, timeout=0.05)
    else:
        print(json.dumps({"listening": args.port}), flush=True)
        StartTcpServer(context=context, address=("127.0.0.1", args.port))


def cmd_poll(args):
    poll(tcp_client(args), args)


def cmd_rtu_poll(args):
    client = ModbusSerialClient(port=args.device, baudrate=args.baud, parity=args.parity, bytesize=8,
                                stopbits=1, timeout=1, retries=0)
    if not client.connect():
        print(json.dumps({"ok": False, "error": "cannot open " + args.device}), flush=True)
        sys.exit(1)
    poll(client, args)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    def common(p, tcp=True):
        p.add_argument("--unit", type=int, default=1)
        if tcp:
            p.add_argument("--host", default="127.0.0.1")
            p.add_argument("--port", type=int, required=True)
            p.add_argument("--source", default=None, help="local address to connect from, e.g. 127.0.0.2")

    p = sub.add_parser("poll")
    common(p)
    p.add_argument("--map", required=True)
    p.add_argument("--seconds", type=float, default=5.0)
    p.add_argument("--period", type=float, default=0.01)
    p.add_argument("--heartbeat", action="store_true", help="also read heartbeat and status each time")
    p.set_defaults(run=cmd_poll)
    p = sub.add_parser("read")
    common(p)
    p.add_argument("--address", type=int, required=True)
    p.add_argument("--count", type=int, default=1)
    p.set_defaults(run=cmd_read)
    p = sub.add_parser("write")
    common(p)
    p.add_argument("--address", type=int, required=True)
    p.add_argument("--values", required=True, help="comma-separated register values")
    p.set_defaults(run=cmd_write)
    p = sub.add_parser("coil")
    common(p)
    p.add_argument("--address", type=int, required=True)
    p.add_argument("--value", type=int, choices=(0, 1), required=True)
    p.set_defaults(run=cmd_coil)
    p = sub.add_parser("strip")
    common(p)
    p.add_argument("--map", required=True)
    p.add_argument("--id", required=True)
    p.add_argument("--width", type=float, default=0.0)
    p.add_argument("--thickness", type=float, default=0.0)
    p.add_argument("--commit", type=int, required=True)
    p.set_defaults(run=cmd_strip)
    p = sub.add_parser("serve")
    common(p)
    p.add_argument("--device", default=None, help="serve Modbus RTU on this serial device instead of TCP")
    p.add_argument("--baud", type=int, default=19200)
    p.add_argument("--parity", default="E")
    p.add_argument("--map", required=True)
    p.add_argument("--set", action="append", default=[], metavar="ADDRESS=VALUE")
    p.add_argument("--set-strip", action="append", metavar="ID,WIDTH,THICKNESS,COMMIT")
    p.set_defaults(run=cmd_serve)
    p = sub.add_parser("rtu-poll")
    common(p, tcp=False)
    p.add_argument("--device", required=True)
    p.add_argument("--baud", type=int, default=19200)
    p.add_argument("--parity", default="E")
    p.add_argument("--map", required=True)
    p.add_argument("--seconds", type=float, default=5.0)
    p.add_argument("--period", type=float, default=0.05)
    p.add_argument("--heartbeat", action="store_true")
    p.set_defaults(run=cmd_rtu_poll)
    args = parser.parse_args()
    args.run(args)


if __name__ == "__main__":
    main()
