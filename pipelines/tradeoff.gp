# Figures of the trade-off atlas (pipelines/tradeoff.py calls this with the variables below).
#   figure='stability_thermal'; csv=...; out=...   energy error and maximum-temperature error against Δt/Δt_crit
#   figure='stability_dem'; csv=...; out=...       DEM largest overlap and final kinetic energy against Δt/Δt_R
#   figure='growth'; bed_csv=...; layer_csv=...; out=...; slope_*=...
#                                                  scan time per mm against the bed's size (full, active) and
#                                                  each stage's time against the print's layer, fitted slopes
#   figure='tradeoff_thermal'; csv=...; out=...; title=...; measured=0|1
#                                                  error against wall time per method and resolution, Pareto front
# Colours: viridis stops (perceptually uniform), one per series.
set terminal pngcairo size 1000,760 font "DejaVu Sans,11" noenhanced
set datafile separator ","
set datafile columnheaders
set datafile missing ""
set grid
set output out
v1 = "#440154"; v2 = "#3b528b"; v3 = "#21918c"; v4 = "#5ec962"; v5 = "#fde725"; v6 = "#b8a000"
lowcut(x) = (x < 1e-16) ? 1e-16 : x
is(s, t) = (s eq t)

if (figure eq "stability_thermal") {
    set multiplot layout 2,1 title "Thermal integrators past their stability bound (316L lattice, melting; " \
        . "diverged runs: x on the top edge)"
    set logscale xy
    set format y "10^{%T}"
    set format y "%.0e"
    set xlabel "Δt / Δt_crit  (Δt_crit = min C_i / Σ G_ij, the explicit bound the tools enforce)"
    set ylabel "energy error |E_stored − E_in| / E_in"
    set yrange [1e-16:1]
    set key right center
    set arrow 1 from 1, graph 0 to 1, graph 1 nohead dt 2 lc "gray40"
    sel(sch, lat, col) = (strcol(1) eq sch && strcol(2) eq lat && column(5) == 0) ? lowcut(column(col)) : NaN
    div(sch, lat, y) = (strcol(1) eq sch && strcol(2) eq lat && column(5) == 1) ? y : NaN
    plot csv using 3:(sel("explicit", "enthalpy", 6)) with linespoints pt 7 lc rgb v1 title "explicit, enthalpy", \
         csv using 3:(sel("explicit", "apparent", 6)) with linespoints pt 5 lc rgb v2 title "explicit, apparent c", \
         csv using 3:(sel("implicit", "enthalpy", 6)) with linespoints pt 9 lc rgb v3 title "implicit, enthalpy", \
         csv using 3:(sel("implicit", "apparent", 6)) with linespoints pt 11 lc rgb v4 title "implicit, apparent c", \
         csv using 3:(sel("explicit-local", "enthalpy", 6)) with linespoints pt 13 lc rgb v6 title "explicit, local bound (x: its own bound)", \
         csv using 3:(div("explicit", "enthalpy", 0.5)) with points pt 2 ps 2 lc rgb v1 notitle, \
         csv using 3:(div("explicit", "apparent", 0.3)) with points pt 2 ps 2 lc rgb v2 notitle, \
         csv using 3:(div("explicit-local", "enthalpy", 0.15)) with points pt 2 ps 2 lc rgb v6 notitle
    set ylabel "maximum temperature error (vs Δt/Δt_crit = 0.05)"
    set yrange [1e-6:1]
    set key right bottom
    plot csv using 3:(sel("explicit", "enthalpy", 8)) with linespoints pt 7 lc rgb v1 title "explicit, enthalpy", \
         csv using 3:(sel("explicit", "apparent", 8)) with linespoints pt 5 lc rgb v2 title "explicit, apparent c", \
         csv using 3:(sel("implicit", "enthalpy", 8)) with linespoints pt 9 lc rgb v3 title "implicit, enthalpy", \
         csv using 3:(sel("implicit", "apparent", 8)) with linespoints pt 11 lc rgb v4 title "implicit, apparent c", \
         csv using 3:(sel("explicit-local", "enthalpy", 8)) with linespoints pt 13 lc rgb v6 title "explicit, local bound (x: its own bound)", \
         0.02 with lines dt 3 lc "black" title "2 %", \
         csv using 3:(div("explicit", "enthalpy", 0.5)) with points pt 2 ps 2 lc rgb v1 notitle, \
         csv using 3:(div("explicit", "apparent", 0.3)) with points pt 2 ps 2 lc rgb v2 notitle, \
         csv using 3:(div("explicit-local", "enthalpy", 0.15)) with points pt 2 ps 2 lc rgb v6 notitle
    unset multiplot
}

if (figure eq "stability_dem") {
    set multiplot layout 2,1 title "DEM sedimentation against the time step and the softened modulus " \
        . "(blown up, caught by the guard: x on the top edge)"
    set logscale xy
    set format y "%.0e"
    set xlabel "Δt / Δt_Rayleigh  (the tools refuse > 0.3 unless forced)"
    set ylabel "largest overlap / smaller diameter"
    set yrange [1e-6:1e-1]
    set key left top
    set arrow 1 from 0.3, graph 0 to 0.3, graph 1 nohead dt 2 lc "gray40"
    sel(E, col) = (abs(column(1) / E - 1) < 1e-6 && column(4) == 0) ? column(col) : NaN
    blew(E, y) = (abs(column(1) / E - 1) < 1e-6 && column(4) == 1) ? y : NaN
    plot csv using 2:(sel(5e6, 5)) with linespoints pt 7 lc rgb v1 title "E = 5 MPa", \
         csv using 2:(sel(5e7, 5)) with linespoints pt 5 lc rgb v3 title "E = 50 MPa (default)", \
         csv using 2:(sel(5e8, 5)) with linespoints pt 9 lc rgb v4 title "E = 500 MPa", \
         csv using 2:(blew(5e6, 0.08)) with points pt 2 ps 2 lc rgb v1 notitle, \
         csv using 2:(blew(5e7, 0.05)) with points pt 2 ps 2 lc rgb v3 notitle, \
         csv using 2:(blew(5e8, 0.03)) with points pt 2 ps 2 lc rgb v4 notitle
    set ylabel "kinetic energy per particle at 20 ms (J)"
    set yrange [1e-19:1e-13]
    plot csv using 2:(sel(5e6, 6)) with linespoints pt 7 lc rgb v1 title "E = 5 MPa", \
         csv using 2:(sel(5e7, 6)) with linespoints pt 5 lc rgb v3 title "E = 50 MPa (default)", \
         csv using 2:(sel(5e8, 6)) with linespoints pt 9 lc rgb v4 title "E = 500 MPa"
    unset multiplot
}

if (figure eq "tradeoff_thermal") {
    nplots = measured ? 3 : 2
    set multiplot layout nplots,1 title "Cost against error: " . title
    set logscale xy
    set xlabel "wall time of lpbf-scan (s)"
    set key outside right top
    set format y "%g"
    # methods: tradeoff.py's METHODS, in its order (passed with -e)
    colours = "#440154 #482576 #414487 #35608d #2a788e #21918c #22a884 #43bf71 #7ad151 #bcdf27 #fde725"
    m(i) = word(methods, i)
    c(i) = word(colours, i)
    # errors of 0 (the reference itself) drawn on the bottom edge
    pick(name, col) = (strcol(3) eq name) ? ((column(col) < 1e-3) ? 1e-1 : 100 * column(col)) : NaN
    set yrange [0.1:100]
    set ylabel "Tmax error vs finest run (%)"
    plot for [i=1:words(methods)] csv using 5:(pick(m(i), 12)) with linespoints pt 7 ps 1.2 lc rgb c(i) title m(i), \
         front_tmax using 1:2 with lines lw 2 dt 2 lc "black" title "Pareto front", \
         2 with lines dt 3 lc "gray30" title "2 %"
    set ylabel "width error vs finest run (%)"
    plot for [i=1:words(methods)] csv using 5:(pick(m(i), 13)) with linespoints pt 7 ps 1.2 lc rgb c(i) title m(i), \
         front_width using 1:2 with lines lw 2 dt 2 lc "black" title "Pareto front", \
         2 with lines dt 3 lc "gray30" title "2 %"
    if (measured) {
        set ylabel "width error vs measured (%)"
        set yrange [1:100]
        plot for [i=1:words(methods)] csv using 5:(pick(m(i), 16)) with linespoints pt 7 ps 1.2 lc rgb c(i) title m(i), \
             front_measured using 1:2 with lines lw 2 dt 2 lc "black" title "Pareto front"
    }
    unset multiplot
}

if (figure eq "growth") {
    set multiplot layout 2,1 title "Cost growth: the bed's size and the print's layers"
    set logscale xy
    set key left top
    set xlabel "particles in the bed"
    set ylabel "scan: wall time per scanned mm (s)"
    plot bed_csv using 1:2 with linespoints pt 7 lc rgb v1 title sprintf("every particle (slope %.2f)", slope_full), \
         bed_csv using 1:3 with linespoints pt 5 lc rgb v3 title sprintf("active region (slope %.2f over >= 60k)", slope_active)
    set xlabel "layer of the default print"
    set ylabel "stage wall time (s)"
    set xrange [0.9:*]
    plot layer_csv using 1:3 with linespoints pt 7 lc rgb v1 title sprintf("scan, active region (slope %.2f)", slope_scan), \
         layer_csv using 1:4 with linespoints pt 5 lc rgb v3 title sprintf("cool (slope %.2f)", slope_cool), \
         layer_csv using 1:5 with linespoints pt 9 lc rgb v4 title sprintf("stress (slope %.2f)", slope_stress)
    unset multiplot
}

if (figure eq "deposition") {
    set multiplot layout 3,1 title "The deposited layer against cost: DEM (moduli, steps) and the geometric method"
    set logscale x
    set key outside right top
    set xlabel "deposition CPU time (s)"
    set xrange [0.005:50]
    demsel(E, col) = (strcol(1) eq "dem" && abs(column(3) / E - 1) < 1e-6) ? column(col) : NaN
    geo(col) = (strcol(1) eq "geometric") ? column(col) : NaN
    set ylabel "solid fraction"
    plot csv using 6:(geo(7)) with points pt 7 ps 1.5 lc rgb v1 title "geometric, bulk", \
         csv using 6:(demsel(5e6, 7)) with linespoints pt 5 lc rgb v2 title "DEM 5 MPa, bulk", \
         csv using 6:(demsel(5e7, 7)) with linespoints pt 5 lc rgb v3 title "DEM 50 MPa, bulk", \
         csv using 6:(demsel(5e8, 7)) with linespoints pt 5 lc rgb v4 title "DEM 500 MPa, bulk", \
         csv using 6:(geo(8)) with points pt 6 ps 1.5 lc rgb v1 title "geometric, scraped layer", \
         csv using 6:(demsel(5e7, 8)) with linespoints pt 4 lc rgb v3 title "DEM 50 MPa, scraped layer", \
         liggghts_packing with lines dt 2 lc "black" title "LIGGGHTS bulk (its scene)", \
         yade_packing with lines dt 3 lc "gray30" title "Yade layer 0-30 um (its powder)"
    set ylabel "coordination (scraped layer)"
    plot csv using 6:(geo(9)) with points pt 7 ps 1.5 lc rgb v1 title "geometric", \
         csv using 6:(demsel(5e6, 9)) with linespoints pt 5 lc rgb v2 title "DEM 5 MPa", \
         csv using 6:(demsel(5e7, 9)) with linespoints pt 5 lc rgb v3 title "DEM 50 MPa", \
         csv using 6:(demsel(5e8, 9)) with linespoints pt 5 lc rgb v4 title "DEM 500 MPa"
    set ylabel "surface roughness Sq (um)"
    plot csv using 6:(geo(10)) with points pt 7 ps 1.5 lc rgb v1 title "geometric", \
         csv using 6:(demsel(5e6, 10)) with linespoints pt 5 lc rgb v2 title "DEM 5 MPa", \
         csv using 6:(demsel(5e7, 10)) with linespoints pt 5 lc rgb v3 title "DEM 50 MPa", \
         csv using 6:(demsel(5e8, 10)) with linespoints pt 5 lc rgb v4 title "DEM 500 MPa", \
         yade_roughness with lines dt 3 lc "gray30" title "Yade layer (its powder)"
    unset multiplot
}
