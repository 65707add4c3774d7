"""Opens a run's stage files in ParaView as one time series (pvpython pipelines/view.py RUN_DIR).

    pvpython pipelines/view.py runs/print --state runs/print/view.pvsm   # then: paraview --state=runs/print/view.pvsm
    pvpython pipelines/view.py runs/print --png last.png                 # the last time step as a picture
    pvpython pipelines/view.py runs/print --stages cooled --color peak_temperature

Reads every L<k>.<stage>.vtkhdf of RUN_DIR (stages deposited, scraped, scanned, cooled by default), ordered by layer
and then by stage, with one VTKHDFReader in file-series mode: time step i is the i-th file. The particles are drawn
as Point Gaussian spheres of their true size (GaussianRadius 1, scaled by the point array `radius` with no scale
function) and coloured by `temperature` (docs/FORMAT.md: /VTKHDF is an UnstructuredGrid of VERTEX cells whose
PointData holds radius, temperature, state, peak_temperature, ...).

The reader is named explicitly because Debian 12's ParaView 5.11 associates its VTKHDF reader with `.hdf` only:
OpenDataFile('L1.cooled.vtkhdf') finds no reader, and the GUI asks which reader to use (pick the VTKHDF one).

NOT RUN HERE: ParaView is not installed on the machine this was written on (Debian 12's python3-paraview conflicts
with python3-vtk9, which the build's libvtk9-dev needs). It was byte-compiled, and its property names were checked
against ParaView 5.11's paraview.simple documentation (VTKHDFReader.FileName: "If more than one file is specified,
the reader will switch to file series mode") and against saved traces of the Point Gaussian representation
(Representation, ShaderPreset, GaussianRadius, ScaleByArray, SetScaleArray, UseScaleFunction).
"""
import argparse
import os
import re
import sys

STAGES = ["deposited", "scraped", "scanned", "cooled"]  # print order within a layer (pipelines/print.mk)
STAGE_FILE = re.compile(r"^L(\d+)\.([A-Za-z_]+)\.vtkhdf$")


def stage_files(run, stages):
    """The run's L<k>.<stage>.vtkhdf files of the given stages, by layer and then in the order of `stages`."""
    found = []
    for name in os.listdir(run):
        m = STAGE_FILE.match(name)
        if m and m.group(2) in stages:
            found.append((int(m.group(1)), stages.index(m.group(2)), os.path.join(run, name)))
    return [path for _, _, path in sorted(found)]


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("run", metavar="RUN_DIR", help="a run directory, e.g. runs/print")
    p.add_argument("--stages", default=",".join(STAGES),
                   help="comma-separated stages, in their order within a layer (default %(default)s; also "
                        "stressed, whose files add von_mises, stress, displacement)")
    p.add_argument("--color", default="temperature", help="point array to colour by (default %(default)s)")
    p.add_argument("--png", help="also render the last time step to this PNG")
    p.add_argument("--state", help="save the session state to this .pvsm (open it with paraview --state=FILE)")
    a = p.parse_args(argv)
    files = stage_files(a.run, [s for s in a.stages.split(",") if s])
    if not files:
        sys.exit("view.py: no L<k>.{%s}.vtkhdf in %s" % (a.stages, a.run))

    from paraview import simple  # only under pvpython / paraview --script

    reader = simple.VTKHDFReader(registrationName=os.path.basename(os.path.normpath(a.run)), FileName=files)
    view = simple.GetActiveViewOrCreate("RenderView")
    display = simple.Show(reader, view)
    display.Representation = "Point Gaussian"
    display.ShaderPreset = "Sphere"
    display.GaussianRadius = 1.0  # with the scale array below: each sphere's radius is its particle's, in metres
    display.ScaleByArray = 1
    display.SetScaleArray = ["POINTS", "radius"]
    display.UseScaleFunction = 0  # the array's values as they are, not mapped through a transfer function
    simple.ColorBy(display, ("POINTS", a.color))
    display.RescaleTransferFunctionToDataRange(True, False)
    display.SetScalarBarVisibility(view, True)

    scene = simple.GetAnimationScene()
    scene.UpdateAnimationUsingDataTimeSteps()  # one time step per file, in the order above
    view.ResetCamera()
    print("view.py: %d files, time step 0 = %s, last = %s" % (len(files), files[0], files[-1]))
    if a.png:
        scene.AnimationTime = reader.TimestepValues[-1] if len(files) > 1 else 0
        simple.SaveScreenshot(a.png, view)
    if a.state:
        simple.SaveState(a.state)
    simple.Render(view)


if __name__ == "__main__":
    main(sys.argv[1:])
