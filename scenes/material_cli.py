"""``canopy material ...``: leaf materials from PROSPECT-D (:func:`scenes.leaf_material.from_prospect`)."""

from __future__ import annotations

import typer

from scenes.leaf_material import PROSPECT_DEFAULTS

app = typer.Typer(help="Leaf materials: PROSPECT-D targets and the slab media fitted to them.",
                  no_args_is_help=True)


@app.command("fit")
def fit(
    out: str = typer.Option(..., "--out", help="material file to write (TOML); a scene names it as "
                                               "[leaf_textures] material = \"FILE\""),
    N: float = typer.Option(PROSPECT_DEFAULTS["N"], "--N", help="PROSPECT leaf structure parameter (>= 1)"),
    cab: float = typer.Option(PROSPECT_DEFAULTS["cab"], "--cab", help="chlorophyll a+b (ug/cm^2)"),
    car: float = typer.Option(PROSPECT_DEFAULTS["car"], "--car", help="carotenoids (ug/cm^2)"),
    ant: float = typer.Option(PROSPECT_DEFAULTS["ant"], "--ant", help="anthocyanins (ug/cm^2)"),
    cbrown: float = typer.Option(PROSPECT_DEFAULTS["cbrown"], "--cbrown", help="brown pigments (fraction, 0-1)"),
    cw: float = typer.Option(PROSPECT_DEFAULTS["cw"], "--cw", help="equivalent water thickness (g/cm^2)"),
    cm: float = typer.Option(PROSPECT_DEFAULTS["cm"], "--cm", help="dry matter content (g/cm^2)"),
    thickness_mm: float = typer.Option(0.17, "--thickness-mm", help="lamina thickness d (mm)"),
    ior: float = typer.Option(1.48, "--ior", help="refractive index of the tissue"),
    roughness: float = typer.Option(0.3, "--roughness", help="cuticle's Beckmann RMS slope m"),
    g: float = typer.Option(0.9, "--g", help="Henyey-Greenstein anisotropy of the path-traced medium"),
    name: str = typer.Option("custom", "--name", help="the material's species name"),
) -> None:
    """Run PROSPECT-D, fit the multipole and transport media to its R and T, write a material file."""
    from scenes.leaf_material import from_prospect, save_material
    from scenes.limits import check_output_file

    path = check_output_file(out, name="--out", suffixes=(".toml",))
    mat = from_prospect(N=N, cab=cab, car=car, ant=ant, cbrown=cbrown, cw=cw, cm=cm, thickness_mm=thickness_mm,
                        ior=ior, roughness=roughness, g=g, species=name)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_material(mat, path)
    R, T = mat.targets("rgb")
    ball = mat.unscattered_fraction("rgb")
    typer.echo(f"{path}: R (RGB) {', '.join(f'{v:.4f}' for v in R)}; T {', '.join(f'{v:.4f}' for v in T)}; "
               f"unscattered share of T {max(ball):.1e} at most")
