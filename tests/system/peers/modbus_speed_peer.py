#!/usr/bin/env python3
"""A minimal Modbus TCP server standing in for a velocimeter or PLC in the acquisition tests.

It answers read holding registers (function 3) and read input registers (function 4) from one
register table, every register holding --value (an unsigned 16-bit count) except as set with
--set ADDRESS=VALUE. It listens on 127.0.0.1 at --port (0: a free port) and prints
"PORT <n>" on stdout once it listens. Written from the protocol specification, standard library
only, so that the test's peer shares no code with the libmodbus client under test.
Stop it (SIGKILL) to make it disappear; stop it with SIGSTOP to make it stop answering.
"""
import argparse
import socket
import socketserver
import struct
import sys

REGISTERS = {}
DEFAULT = 0


def read_exactly(sock, n):
    data = b""
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        if not chunk:
            return None
        data += chunk
    return data


class Handler(socketserver.BaseRequestHandler):
    def handle(self):
        sock = self.request
        while True:
            header = read_exactly(sock, 7)
            if header is None:
                return
            tid, pid, length, unit = struct.unpack(">HHHB", header)
            pdu = read_exactly(sock, length - 1)
            if pdu is None:
                return
            function = pdu[0]
            if function in (3, 4) and len(pdu) >= 5:
                address, count = struct.unpack(">HH", pdu[1:5])
                if not 1 <= count <= 125 or address + count > 65536:
                    reply = struct.pack(">BB", function | 0x80, 3)
                else:
                    values = [REGISTERS.get(a, DEFAULT) for a in range(address, address + count)]
                    reply = struct.pack(">BB", function, 2 * count) + struct.pack(">%dH" % count, *values)
            else:
                reply = struct.pack(">BB", (function | 0x80) & 0xFF, 1)
            sock.sendall(struct.pack(">HHHB", tid, pid, len(reply) + 1, unit) + reply)


class Server(socketserver.ThreadingTCPServer):
    allow_reuse_address = True
    daemon_threads = True


def main():
    global DEFAULT
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--port", type=int, default=0)
    parser.add_argument("--value", type=int, default=0, help="value of every register (0..65535)")
    parser.add_argument("--set", action="append", default=[], metavar="ADDRESS=VALUE")
    args = parser.parse_args()
    DEFAULT = args.value & 0xFFFF
    for item in args.set:
        address, value = item.split("=")
        REGISTERS[int(address)] = int(value, 0) & 0xFFFF
    with Server(("127.0.0.1", args.port), Handler) as server:
        print("PORT %d" % server.server_address[1], flush=True)
        server.serve_forever()


if __name__ == "__main__":
    sys.exit(main())
