; lpbf laser G-code (dialect: docs/GCODE.md)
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
