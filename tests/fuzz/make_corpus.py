#!/usr/bin/env python3
"""Writes the fuzz targets' seed corpora, tests/fuzz/corpus/<target>/, from the project's own files and formats:
the cube of data/parts as ASCII and binary STL, G-code in the writer's dialect and the reader's (docs/GCODE.md), CLI
files ASCII and binary (docs/CLI_FORMAT.md), the unit strings the tools take, and byte strings that choose stage-file
mutations (tests/fuzz/fuzz_targets.cpp). Run from the repository root: python3 tests/fuzz/make_corpus.py"""
import os
import struct

C = 'tests/fuzz/corpus'


def put(path, data):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, 'wb') as f:
        f.write(data if isinstance(data, bytes) else data.encode())


# STL: the project's cube as shipped (ASCII), as binary (also with a header starting "solid"), two solids with CRLF.
src = open('data/parts/cube-1x1x0.6mm.stl', 'rb').read()
put(f'{C}/stl/cube_ascii.stl', src)
tris, cur = [], []
for line in src.decode().splitlines():
    t = line.split()
    if t and t[0] == 'vertex':
        cur.append(tuple(map(float, t[1:4])))
    if t and t[0] == 'endloop':
        tris.append(cur)
        cur = []
b = bytearray(b'lpbf fuzz seed: cube-1x1x0.6mm'.ljust(80, b' ')) + struct.pack('<I', len(tris))
for tr in tris:
    b += struct.pack('<3f', 0, 0, 0)
    for v in tr:
        b += struct.pack('<3f', *v)
    b += b'\0\0'
put(f'{C}/stl/cube_binary.stl', bytes(b))
put(f'{C}/stl/cube_binary_solid_header.stl', b'solid' + bytes(b[5:]))
facets = src.decode().split('  facet')[1:]
two = ('solid a\n  facet' + '  facet'.join(facets[:6]).split('endsolid')[0] + 'endsolid a\nsolid b\n  facet' +
       '  facet'.join(facets[6:])).replace('\n', '\r\n')
put(f'{C}/stl/two_solids_crlf.stl', two)

# G-code: the writer's dialect (docs/GCODE.md) and what the reader also accepts.
put(f'{C}/gcode/writer.gcode', """; lpbf laser G-code (dialect: docs/GCODE.md)
; part: cube-1x1x0.6mm.stl
; units: X Y Z in mm (G21, absolute G90), F in mm/min, S = laser power in W, G4 P = dwell in ms
; G0 = jump (laser off), G1 = exposed move while the laser is on (M3 ... M5)
G21 G90
G0 X1.234568 Y-2.345679
;LAYER:1 Z:0.03
G0 Z0.03
G0 X0 Y0
M3 S200
G1 X1 Y0 F60000
G1 X1 Y1
G1 X0 Y1 S150
G1 X0 Y0
M5
G4 P2.5
;LAYER:2 Z:0.06
G0 Z0.06
G0 X0.1 Y0.1
M3 S200
G1 X0.9 Y0.1 F48000
G1 X0.9 Y0.9
M5
""")
put(f'{C}/gcode/arcs.gcode', """G21 G90
;LAYER:1 Z:0.03
G0 X0 Y0
M3 S180
G1 X1 Y0 F30000
G2 X2 Y1 I0 J1
G3 X1 Y2 R1
G2 X1 Y2 I0 J-0.5
G3 X0 Y1 R-1 F12000
M5
""")
checked = 'N20 G0 X0.01 Y0.02'
checksum = 0
for ch in checked:
    checksum ^= ord(ch)
put(f'{C}/gcode/dialect.gcode', """%
N10 G20 G91 (inches, relative)
""" + checked + '*' + str(checksum) + """
G1 Z0.001 F600
m4 s95.5
g1x0.04y0 ; exposed
G1 X 0 Y 0.04
G4 S0.002
M3 S0
G1 X-0.04
M5
G90 G21
G0 Z0.5
G4 P10
M2
%
""")

# CLI: ASCII with polylines, hatches and header extras; binary with the long and the short commands.
put(f'{C}/cli/square_ascii.cli', """$$HEADERSTART
// lpbf fuzz seed: cube-1x1x0.6mm, two layers //
$$ASCII
$$UNITS/0.001
$$VERSION/200
$$LABEL/1,part1
$$DATE/230101
$$DIMENSION/0.000000,0.000000,0.030000,1.000000,1.000000,0.060000
$$LAYERS/2
$$USERDATA/lpbf,4,$$x$
$$HEADEREND
$$GEOMETRYSTART
$$LAYER/30
$$POWER/200
$$POLYLINE/1,1,5,0,0,1000,0,1000,1000,0,1000,0,0
$$POLYLINE/1,0,5,200,200,200,800,800,800,800,200,200,200
$$HATCHES/1,2,100,100,900,100,900,200,100,200
$$LAYER/60$$POLYLINE/1,2,2,0,0,1000,1000
$$HATCHES/1,1,
100,300,
900,300
$$GEOMETRYEND
""")


def binary_cli(short, signed=False):
    h = ('$$HEADERSTART\n$$BINARY\n$$UNITS/0.001\n$$VERSION/200\n' +
         ('$$DIMENSION/-1.000000,-1.000000,0.030000,1.000000,1.000000,0.060000\n' if signed else '') +
         '$$LAYERS/2\n$$HEADEREND')
    b = bytearray(h.encode())
    shift = 500 if signed else 0
    pts = [(x - shift, y - shift) for x, y in [(0, 0), (1000, 0), (1000, 1000), (0, 1000), (0, 0)]]
    s16 = '<hh' if signed else '<HH'
    for z in (30, 60):
        if short:
            b += struct.pack('<HH', 128, z) + struct.pack('<HHHH', 129, 1, 1, len(pts))
            for x, y in pts:
                b += struct.pack(s16, x, y)
            b += struct.pack('<HHH', 131, 1, 1) + struct.pack('<hhhh' if signed else '<HHHH', 100 - shift, 100 - shift,
                                                            900 - shift, 100 - shift)
        else:
            b += struct.pack('<Hf', 127, z) + struct.pack('<Hiii', 130, 1, 1, len(pts))
            for x, y in pts:
                b += struct.pack('<ff', x, y)
            b += struct.pack('<Hii', 132, 1, 1) + struct.pack('<ffff', 100, 100, 900, 100)
    return bytes(b)


put(f'{C}/cli/square_binary_long.cli', binary_cli(False))
put(f'{C}/cli/square_binary_short.cli', binary_cli(True))
put(f'{C}/cli/square_binary_signed_short.cli', binary_cli(True, True))

# Units: what the tools' options and the material files take.
for i, u in enumerate(['45W', '0.045kW', '120mm/s', '7200mm/min', '60um', '303K', '1.2ms', '200GPa', '2.68e5J/kg',
                       '60/mm', '1mm,1mm', '0.3mm,0.15mm,0', '15W/m/K', '500J/kg/K', '7950kg/m^3', '5deg', '0.7rad',
                       '1e-4m2', '2.5h', ' +3.5 Hz ', '-40uN', '1.5 g/cm3', '1kg*m^2/s^3']):
    put(f'{C}/units/unit_{i:02d}.txt', u)

# Stage file (structure-aware): the bytes are the particle count, then one choice per attribute, group and dataset
# in writing order (0 = as a valid file has it; see write_fuzzed_stage_file), plus the counts of the optional parts.
# Offsets below were found with LPBF_FUZZ_VERBOSE=1 build-fuzz/fuzz_stage_file FILE, which prints what was read.
S = f'{C}/stage_file'
put(f'{S}/valid_empty.bin', b'')
put(f'{S}/valid_4_particles.bin', b'\x04')
layer_and_bonds = [0] * 8 + [3] + [0] * 5  # /layer and its four values, 3 bonds, /contacts/bonds
springs = [1, 2] + [0] * 8                 # /mechanics with 2 springs
observables = [0, 2] + [3, 0, 0, 0, 0, 2, 0, 0] + [2, 0, 0, 0, 0, 0, 0, 0]  # 2 observables, 3 and 2 samples
put(f'{S}/valid_everything.bin', bytes([4] + [0] * 36 + [2, 2, 0, 0, 3, 0, 0, 1, 0] + layer_and_bonds + springs +
                                       observables))
# One mutation (1..15, see enum Mutation) of: Conventions, stage, position, its unit, radius, /layer/index, config.
for mutation in range(1, 16):
    for name, pos in (('conventions', 1), ('stage', 4), ('position', 21), ('position_unit', 22), ('radius', 25),
                      ('layer_index', 40), ('config', 57)):
        put(f'{S}/{name}_mutation_{mutation:02d}.bin', bytes([3] + [0] * (pos - 1) + [mutation, 3]))
