"""``report.html``: one self-contained page to accept or reject a repair.

The page holds everything inline: CSS in a ``<style>`` element, the figures as base64 PNG
``data:`` URIs, the 3D view as a small JavaScript canvas viewer (no library: a triangulated
surface, painter's algorithm on a 2D canvas, drag to rotate, wheel to zoom) with its data in a
``<script type="application/json">`` element. There is no external URL at all, so it opens offline
and can be mailed as one file. plotly's self-contained page would be ~5 MB; this one is a few
hundred KB.

Sections of the page: verdict summary (the checks an engineer looks at first), input, messages,
per-section table (points, density verdict, registration RMS, deformation residual, iterations,
uncertainty, and the error per section once ``compare`` has run), the error summary and figures,
the 3D view, timings per stage, and the files of the folder.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import json
import math

import numpy as np

__all__ = ["render_report", "viewer_data"]

#: Residuals of the final curve at the measured points above this (mm) are flagged: the deformation
#: should reproduce the points to round-off (the paper's constraint is exact).
RESIDUAL_FLAG = 1e-4

#: The largest error in the repaired region reported by Lyu et al. 2017 (section 8, figure 12), mm.
PAPER_REPAIRED_MAX = 0.025

_CSS = """
body{font-family:-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:0;color:#1b1b1b;
background:#f6f7f9}
main{max-width:1180px;margin:0 auto;padding:18px 24px 48px}
h1{font-size:22px;margin:8px 0 4px}h2{font-size:17px;margin:28px 0 8px;border-bottom:1px solid #ccd;
padding-bottom:3px}
.sub{color:#555;font-size:13px;margin-bottom:10px}
table{border-collapse:collapse;font-size:12.5px;background:#fff}
th,td{border:1px solid #d4d7dd;padding:3px 7px;text-align:right;white-space:nowrap}
th{background:#eef0f4;font-weight:600}td.l,th.l{text-align:left}
tr.repaired td:first-child{border-left:4px solid #d62728}
.ok{background:#e5f5e0;color:#1a6b1a}.bad{background:#fde0dc;color:#a30f0f;font-weight:600}
.warn{background:#fff2cc;color:#7a5a00}.na{color:#999}
.cards{display:flex;flex-wrap:wrap;gap:10px;margin:10px 0}
.card{background:#fff;border:1px solid #d4d7dd;border-radius:6px;padding:8px 12px;min-width:170px}
.card b{display:block;font-size:18px;margin-top:2px}.card.ok b{color:#1a6b1a}.card.bad b{color:#a30f0f}
.card span{font-size:12px;color:#555}
figure{margin:10px 0;background:#fff;border:1px solid #d4d7dd;padding:6px}
figure img{max-width:100%;display:block}figcaption{font-size:12px;color:#444;margin-top:4px}
ul.msg{font-size:13px;background:#fff;border:1px solid #d4d7dd;padding:8px 8px 8px 28px}
#viewer{background:#fff;border:1px solid #d4d7dd;padding:6px;position:relative}
#viewer canvas{display:block;width:100%;height:520px;cursor:grab;background:#fbfbfd}
#viewer .bar{font-size:12px;margin-bottom:4px}
#legend{display:flex;align-items:center;gap:6px;font-size:12px;margin-top:4px}
#legend .grad{width:260px;height:12px;border:1px solid #999}
code{font-size:12px}.wide{overflow-x:auto}
"""

# The 3D viewer: no library. Vertices are in the blade frame (e1, e2, height); the height axis is
# up on the screen. Painter's algorithm: triangles sorted back to front each frame, each filled
# with its colour times a Lambert shade (two-sided, a light from the viewer).
_VIEWER_JS = r"""
(function(){
var el=document.getElementById('surface-data');if(!el)return;
var D=JSON.parse(el.textContent),cv=document.getElementById('view'),ctx=cv.getContext('2d');
var nu=D.nu,nv=D.nv,P=D.xyz,N=nu*nv,sel=document.getElementById('field'),pts=D.points||[];
var cx=0,cy=0,cz=0,i,j;for(i=0;i<N;i++){cx+=P[3*i];cy+=P[3*i+1];cz+=P[3*i+2];}
cx/=N;cy/=N;cz/=N;var R=0;for(i=0;i<N;i++){var dx=P[3*i]-cx,dy=P[3*i+1]-cy,dz=P[3*i+2]-cz;
R=Math.max(R,Math.sqrt(dx*dx+dy*dy+dz*dz));}
var T=[];for(j=0;j<nv-1;j++){for(i=0;i<(D.closed?nu:nu-1);i++){var a=j*nu+i,b=j*nu+(i+1)%nu,
c=(j+1)*nu+(i+1)%nu,d=(j+1)*nu+i;T.push([a,b,c],[a,c,d]);}}
var YAW=D.yaw||0,yaw=YAW,pitch=0.25,zoom=1.0,field=0;
function ramp(t){/* diverging blue-white-red, t in [-1,1] */t=Math.max(-1,Math.min(1,t));
 if(t<0){var s=-t;return [255-s*(255-33),255-s*(255-102),255-s*(255-172)];}
 return [255-t*(255-178),255-t*(255-24),255-t*(255-43)];}
function seq(t){t=Math.max(0,Math.min(1,t));return [255-t*(255-203),230-t*(230-24),200-t*(200-29)];}
function colours(){var F=D.fields[field],V=F.values,out=new Array(N),lo=F.min,hi=F.max;
 for(var k=0;k<N;k++){var v=V[k];if(v===null||v===undefined||isNaN(v)){out[k]=[176,186,204];continue;}
  out[k]=F.kind==='diverging'?ramp(hi>0?v/hi:0):F.kind==='mask'?[203,24,29]:
   seq(hi>lo?(v-lo)/(hi-lo):1);}
 var g=document.getElementById('grad'),lab=document.getElementById('legend-text');
 if(F.kind==='diverging'){g.style.background='linear-gradient(90deg,rgb(33,102,172),#fff,rgb(178,24,43))';
  lab.textContent=(-hi).toFixed(1)+' \u2026 0 \u2026 +'+hi.toFixed(1)+' '+F.unit+'   (grey: no value)';}
 else if(F.kind==='mask'){g.style.background='linear-gradient(90deg,rgb(176,186,204) 50%,rgb(203,24,29) 50%)';
  lab.textContent='grey: '+(F.none||'other')+'   red: '+F.name;}
 else{g.style.background='linear-gradient(90deg,rgb(255,230,200),rgb(203,24,29))';
  lab.textContent=(hi-lo>1e-9?lo.toFixed(1)+' \u2026 '+hi.toFixed(1):hi.toFixed(1))+' '+F.unit+
   '   (grey: '+(F.none||'no value')+')';}
 return out;}
var C=colours();
function draw(){var w=cv.clientWidth,h=cv.clientHeight,dpr=window.devicePixelRatio||1;
 if(cv.width!==Math.round(w*dpr)){cv.width=Math.round(w*dpr);cv.height=Math.round(h*dpr);}
 ctx.setTransform(dpr,0,0,dpr,0,0);ctx.clearRect(0,0,w,h);
 var cyw=Math.cos(yaw),syw=Math.sin(yaw),cp=Math.cos(pitch),sp=Math.sin(pitch);
 var s=zoom*0.45*Math.min(w,h)/R,X=new Float64Array(N),Y=new Float64Array(N),Z=new Float64Array(N);
 for(var k=0;k<N;k++){var x=P[3*k]-cx,y=P[3*k+1]-cy,z=P[3*k+2]-cz;
  var x1=cyw*x-syw*y,y1=syw*x+cyw*y;/* yaw about the height axis */
  var yy=cp*z-sp*y1,zz=sp*z+cp*y1;/* pitch about the screen x axis; zz: towards the viewer */
  X[k]=w/2+s*x1;Y[k]=h/2-s*yy;Z[k]=zz;}
 var showp=document.getElementById('showpts').checked,np=showp?pts.length/3:0,PX=[],PY=[];
 var order=T.map(function(t,n){return [(Z[t[0]]+Z[t[1]]+Z[t[2]])/3,n];});
 for(var p=0;p<np;p++){var x=pts[3*p]-cx,y=pts[3*p+1]-cy,z=pts[3*p+2]-cz;
  var x1=cyw*x-syw*y,y1=syw*x+cyw*y;PX.push(w/2+s*x1);PY.push(h/2-s*(cp*z-sp*y1));
  order.push([sp*z+cp*y1+1e-3*R,-1-p]);}/* a point on the surface draws after its triangle */
 order.sort(function(a,b){return a[0]-b[0];});
 for(var q=0;q<order.length;q++){if(order[q][1]<0){var pi=-1-order[q][1];ctx.fillStyle='#111';
   ctx.fillRect(PX[pi]-1.2,PY[pi]-1.2,2.4,2.4);continue;}
  var t=T[order[q][1]],a=t[0],b=t[1],c=t[2];
  var ux=X[b]-X[a],uy=Y[b]-Y[a],vx=X[c]-X[a],vy=Y[c]-Y[a];
  var ex=(P[3*b]-P[3*a]),ey=(P[3*b+1]-P[3*a+1]),ez=(P[3*b+2]-P[3*a+2]);
  var fx=(P[3*c]-P[3*a]),fy=(P[3*c+1]-P[3*a+1]),fz=(P[3*c+2]-P[3*a+2]);
  var nx=ey*fz-ez*fy,ny=ez*fx-ex*fz,nz=ex*fy-ey*fx,nl=Math.sqrt(nx*nx+ny*ny+nz*nz)||1;
  var n1y=syw*nx+cyw*ny,nzv=(sp*nz+cp*n1y)/nl;var sh=0.35+0.65*Math.abs(nzv);
  var ca=C[a],cb=C[b],cc=C[c];
  ctx.fillStyle='rgb('+Math.round(sh*(ca[0]+cb[0]+cc[0])/3)+','+Math.round(sh*(ca[1]+cb[1]+cc[1])/3)+','+
   Math.round(sh*(ca[2]+cb[2]+cc[2])/3)+')';
  ctx.beginPath();ctx.moveTo(X[a],Y[a]);ctx.lineTo(X[b],Y[b]);ctx.lineTo(X[c],Y[c]);ctx.closePath();
  ctx.fill();ctx.strokeStyle=ctx.fillStyle;ctx.lineWidth=0.6;ctx.stroke();}
 ctx.fillStyle='#444';ctx.font='12px sans-serif';
 ctx.fillText('drag: rotate   wheel: zoom   double-click: reset',8,h-8);}
var drag=null;cv.addEventListener('mousedown',function(e){drag=[e.clientX,e.clientY];});
window.addEventListener('mouseup',function(){drag=null;});
window.addEventListener('mousemove',function(e){if(!drag)return;yaw+=(e.clientX-drag[0])*0.01;
 pitch=Math.max(-1.55,Math.min(1.55,pitch+(e.clientY-drag[1])*0.01));drag=[e.clientX,e.clientY];
 requestAnimationFrame(draw);});
cv.addEventListener('wheel',function(e){e.preventDefault();zoom*=Math.exp(-e.deltaY*0.001);
 requestAnimationFrame(draw);},{passive:false});
cv.addEventListener('dblclick',function(){yaw=YAW;pitch=0.25;zoom=1;draw();});
D.fields.forEach(function(F,k){var o=document.createElement('option');o.value=k;o.textContent=F.name;
 sel.appendChild(o);});
sel.addEventListener('change',function(){field=+sel.value;C=colours();draw();});
document.getElementById('showpts').addEventListener('change',draw);
window.addEventListener('resize',draw);draw();
})();
"""


def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _num(x, fmt: str = "{:.3g}", scale: float = 1.0) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return '<span class="na">&ndash;</span>'
    return _e(fmt.format(float(x) * scale))


def _img(png: bytes, alt: str) -> str:
    return f'<img alt="{_e(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode()}">'


def _verdict_cell(verdict) -> str:
    if verdict is None:
        return '<td class="na">&ndash;</td>'
    cls = "ok" if verdict == "ok" else "bad"
    return f'<td class="{cls}">{_e(verdict)}</td>'


def _sections_table(outputs, summary: dict, error: dict | None) -> str:
    err_by_id = {int(r["section"]): r for r in (error or {}).get("sections", [])}
    head = ["section", "status", "height<br>(mm)", "points", "ref.", "registration<br>RMS (µm)",
            "max residual<br>(mm)", "iter.", "uncertainty<br>(µm)", "density part",
            "l / l0<br>(mm)", "m<br>(m_min..m_max)", "density"]
    if error:
        head += ["error max<br>(µm)", "error RMS<br>(µm)", "max in gap<br>(µm)"]
    rows = []
    by_id = {int(r["section"]): r for r in summary.get("sections", []) if "section" in r}
    ids = [int(s) for s in outputs.section_ids] if outputs is not None else sorted(by_id)
    for sid in ids:
        r = by_id.get(sid, {})
        status = r.get("status") or (outputs.status[outputs.index_of(sid)] if outputs else "")
        dens = r.get("density") or {}
        res = r.get("max_residual")
        res_cls = "bad" if res is not None and res > RESIDUAL_FLAG else ""
        m_range = (f"{dens['m_min']:.3g}..{dens['m_max']:.3g}"
                   if dens.get("m_min") is not None and dens.get("m_max") is not None else None)
        cells = [
            f'<td class="l">{_e(sid)}</td>',
            f'<td class="l">{_e(status)}</td>',
            f"<td>{_num(r.get('height'), '{:.3f}')}</td>",
            f"<td>{_num(r.get('n_points'), '{:.0f}')}</td>",
            f"<td>{_num(r.get('reference'), '{:.0f}')}</td>",
            f"<td>{_num(r.get('registration_rms'), '{:.2f}', 1000)}</td>",
            f'<td class="{res_cls}">{_num(res, "{:.2e}") if res else ("0" if res == 0 else _num(None))}'
            f'{" &#9888;" if res_cls else ""}</td>',
            f"<td>{_num(r.get('deformation_iterations'), '{:.0f}')}</td>",
            f"<td>{_num(r.get('uncertainty'), '{:.2f}', 1000)}</td>",
            f'<td class="l">{_e(dens.get("part") or "")}</td>',
            f"<td>{_num(dens.get('l'), '{:.2f}')} / {_num(dens.get('l0'), '{:.2f}')}</td>"
            if dens else f"<td>{_num(None)}</td>",
            f"<td>{_num(dens.get('m'), '{:.0f}')} ({_e(m_range)})</td>" if m_range
            else f"<td>{_num(dens.get('m'), '{:.0f}')}</td>",
            _verdict_cell(dens.get("verdict")),
        ]
        if error:
            er = err_by_id.get(sid, {})
            cells += [f"<td>{_num(er.get('max'), '{:.2f}', 1000)}</td>",
                      f"<td>{_num(er.get('rms'), '{:.2f}', 1000)}</td>",
                      f"<td>{_num(er.get('gap_max'), '{:.2f}', 1000)}</td>"]
        cls = ' class="repaired"' if status == "repaired" else ""
        rows.append(f"<tr{cls}>{''.join(cells)}</tr>")
    header = "".join(f'<th class="l">{h}</th>' if i < 2 or h == "density part" else f"<th>{h}</th>"
                     for i, h in enumerate(head))
    return (f'<div class="wide"><table id="sections"><thead><tr>{header}</tr></thead>'
            f"<tbody>{''.join(rows)}</tbody></table></div>")


def _card(title: str, value: str, note: str = "", cls: str = "") -> str:
    return (f'<div class="card {cls}"><span>{_e(title)}</span><b>{value}</b>'
            f'<span>{_e(note)}</span></div>')


def _cards(summary: dict, error: dict | None) -> str:
    rows = summary.get("sections", [])
    n_rep = sum(1 for r in rows if r.get("status") == "repaired")
    cards = [_card("sections", f"{len(rows)}", f"{n_rep} repaired; status "
                   f"{'detected' if summary.get('status_detected') else 'given'}")]
    verdicts = [(r.get("density") or {}).get("verdict") for r in rows if r.get("status") == "repaired"]
    flagged = [v for v in verdicts if v not in (None, "ok")]
    if verdicts:
        cards.append(_card("point density", "ok" if not flagged else f"{len(flagged)} flagged",
                           "m within [m_min, m_max] on the defect's part",
                           "ok" if not flagged else "bad"))
    res = [r.get("max_residual") for r in rows if r.get("max_residual") is not None]
    if res:
        worst = max(res)
        cards.append(_card("max residual at measured points", f"{worst:.2e} mm",
                           f"flag above {RESIDUAL_FLAG:g} mm",
                           "ok" if worst <= RESIDUAL_FLAG else "bad"))
    unc = [r.get("uncertainty") for r in rows if r.get("uncertainty") is not None]
    if unc:
        cards.append(_card("repair uncertainty", f"{max(unc) * 1000:.2f} µm",
                           "estimated gap error (hold-out miss of the fill, or the "
                           "up/down disagreement of the chains)"))
    if error:
        rep = error.get("repaired") or {}
        if rep.get("max") is not None:
            good = rep["max"] <= PAPER_REPAIRED_MAX
            cards.append(_card("error in the repaired region", f"{rep['max'] * 1000:.1f} µm max",
                               f"RMS {rep['rms'] * 1000:.1f} µm; paper: < "
                               f"{PAPER_REPAIRED_MAX * 1000:.0f} µm", "ok" if good else "bad"))
        al = error.get("all") or {}
        if al.get("max") is not None:
            cards.append(_card("error, whole surface", f"{al['max'] * 1000:.1f} µm max",
                               f"RMS {al['rms'] * 1000:.1f} µm"))
    return f'<div class="cards">{"".join(cards)}</div>'


def _timings_table(summary: dict, error: dict | None) -> str:
    parts = []
    for title, t in (("repair", summary.get("timings") or {}), ("compare", (error or {}).get("timings") or {})):
        if not t:
            continue
        stages = {k: v for k, v in t.items() if k != "total"}
        rows = "".join(f'<tr><td class="l">{_e(k)}</td><td>{_num(v, "{:.3f}")}</td></tr>'
                       for k, v in stages.items())
        total = t.get("total", sum(v for v in stages.values() if isinstance(v, (int, float))))
        parts.append(f'<table style="display:inline-table;margin-right:16px"><thead><tr>'
                     f'<th class="l">{_e(title)} stage</th><th>s</th></tr></thead><tbody>{rows}'
                     f'<tr><th class="l">total</th><th>{total:.3f}</th></tr></tbody></table>')
    return "".join(parts) or "<p>No timings recorded.</p>"


def _error_block(error: dict, figures: dict) -> str:
    def srow(name, s):
        return (f'<tr><td class="l">{_e(name)}</td><td>{_num(s.get("max"), "{:.2f}", 1000)}</td>'
                f'<td>{_num(s.get("mean"), "{:.2f}", 1000)}</td><td>{_num(s.get("rms"), "{:.2f}", 1000)}</td>'
                f'<td>{_num(s.get("signed_min"), "{:+.2f}", 1000)}</td>'
                f'<td>{_num(s.get("signed_max"), "{:+.2f}", 1000)}</td>'
                f'<td>{_num(s.get("n_points"), "{:.0f}")}</td></tr>')

    design = error.get("design") or {}
    fit = design.get("fit")
    design_line = (f"Design: <code>{_e(design.get('path', '?'))}</code> ({_e(design.get('kind', '?'))}"
                   + (f"; lofted from {design.get('n_sections')} sections, design points within "
                      f"{fit * 1000:.2g} µm of the loft" if fit is not None else "") + ").")
    table = ('<table><thead><tr><th class="l">region</th><th>max (µm)</th><th>mean (µm)</th>'
             '<th>RMS (µm)</th><th>signed min</th><th>signed max</th><th>samples</th></tr></thead>'
             f"<tbody>{srow('repaired region', error.get('repaired') or {})}"
             f"{srow('whole surface', error.get('all') or {})}</tbody></table>")
    region = error.get("repaired_region") or {}
    figs = []
    if "error_map" in figures:
        figs.append(f"<figure>{_img(figures['error_map'], 'error map')}<figcaption>Error map: the "
                    "surface unrolled (position along the section from the leading edge against "
                    "height), normal deviation from the design in µm (red: outside the design's "
                    "material, blue: inside); the repaired region outlined; dots: measured points."
                    "</figcaption></figure>")
    if "sections_overlay" in figures:
        figs.append(f"<figure>{_img(figures['sections_overlay'], 'section overlays')}<figcaption>"
                    "The repaired sections with the largest error: design, repaired curve (its "
                    "repaired stretch in red), measured points and reference section, enlarged "
                    "where the error is largest; right: the deviation along the section (gap "
                    "shaded).</figcaption></figure>")
    return (f"<p class=\"sub\">{design_line} Mean and RMS are area-weighted; signed values are "
            f"positive outside the design's material. {_e(error.get('n_u', '?'))} x "
            f"{_e(error.get('n_v', '?'))} samples.</p>{table}"
            f"<p class=\"sub\">{_e(region.get('definition', ''))}.</p>{''.join(figs)}")


def _facing_yaw(local: np.ndarray, fields) -> float:
    """Initial rotation about the height axis that turns the largest value of the first field
    (the worst deviation, or the repaired region) towards the viewer."""
    if not fields:
        return 0.0
    v = np.abs(np.asarray(fields[0]["values"], dtype=np.float64))
    if not np.isfinite(v).any():
        return 0.0
    n_v, n_u = v.shape
    j, i = np.unravel_index(int(np.nanargmax(v)), v.shape)
    # Outward normal there from the grid: (along u) x (up the span), u running counter-clockwise.
    du = local[j, (i + 1) % n_u] - local[j, (i - 1) % n_u]
    dv = local[min(j + 1, n_v - 1), i] - local[max(j - 1, 0), i]
    normal = np.cross(du, dv)
    if not np.linalg.norm(normal[:2]) > 0:
        return 0.0
    # The viewer looks along -y1 with y1 = sin(yaw) x + cos(yaw) y: turn the normal to +y1.
    return float(np.arctan2(normal[0], normal[1]))


def viewer_data(points, fields, frame, *, measured=None, closed: bool = True) -> dict:
    """Data of the 3D view: a (n_v, n_u, 3) grid in the blade frame and scalar fields on it.

    Parameters
    ----------
    points : (n_v, n_u, 3) float
    fields : list of dict
        Each ``{"name", "unit", "kind": "diverging" | "sequential", "values": (n_v, n_u)}``
        (NaN: no value, drawn grey).
    frame : Frame
        The blade frame; vertices go as (e1, e2, height) so that the height is up on the screen.
    measured : (m, 3) float, optional
    """
    p = np.asarray(points, dtype=np.float64)
    n_v, n_u = p.shape[:2]
    local = p.reshape(-1, 3) @ frame.matrix.T

    def flat(a, nd=4):
        return [None if not np.isfinite(x) else round(float(x), nd) for x in np.ravel(a)]

    out_fields = []
    for f in fields:
        v = np.asarray(f["values"], dtype=np.float64)
        finite = v[np.isfinite(v)]
        if f["kind"] == "diverging":
            lo, hi = 0.0, float(np.max(np.abs(finite))) if finite.size else 1.0
        else:
            lo = float(finite.min()) if finite.size else 0.0
            hi = float(finite.max()) if finite.size else 1.0
        out_fields.append({"name": f["name"], "unit": f.get("unit", ""), "kind": f["kind"],
                           "none": f.get("none", "no value"), "min": lo, "max": hi,
                           "values": flat(v, 3)})
    data = {"nu": int(n_u), "nv": int(n_v), "closed": bool(closed), "xyz": flat(local, 4),
            "fields": out_fields, "yaw": _facing_yaw(local.reshape(n_v, n_u, 3), fields)}
    if measured is not None and len(measured):
        data["points"] = flat(np.asarray(measured, float) @ frame.matrix.T, 4)
    return data


def render_report(*, summary: dict, outputs=None, error: dict | None = None,
                  figures: dict | None = None, viewer: dict | None = None,
                  viewer_note: str = "", files: list | None = None, notes: list | None = None) -> str:
    """The HTML text of ``report.html``.

    Parameters
    ----------
    summary : dict
        ``summary.json``.
    outputs : RepairOutputs, optional
    error : dict, optional
        ``error.json`` (with ``compare`` run).
    figures : dict of bytes
        PNG bytes by name: ``error_map``, ``sections_overlay``, ``repaired_sections``.
    viewer : dict, optional
        :func:`viewer_data`.
    files : list of str
        The folder's files.
    notes : list of str
        Parts that could not be made, and why.
    """
    figures = figures or {}
    title = summary.get("input") or (str(outputs.out_dir) if outputs is not None else "repair")
    stamp = _dt.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    parts = [
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">",
        f"<title>bladerepair report: {_e(title)}</title><style>{_CSS}</style></head><body><main>",
        f"<h1>Blade repair report</h1><div class=\"sub\">{_e(title)} &middot; generated {stamp} "
        f"&middot; deformation mode {_e(summary.get('deformation_mode', '?'))} &middot; units mm"
        "</div>",
        _cards(summary, error),
        "<h2>Input</h2><table><tbody>",
        f'<tr><td class="l">measurement file</td><td class="l">{_e(summary.get("input", "?"))}</td></tr>',
        f'<tr><td class="l">measured points</td><td class="l">{_e(summary.get("n_points", "?"))}</td></tr>',
        f'<tr><td class="l">probe radius</td><td class="l">'
        f'{_e(summary.get("probe_radius") if summary.get("probe_radius") is not None else "none (surface points)")}</td></tr>',
        f'<tr><td class="l">sections / repaired</td><td class="l">{_e(summary.get("n_sections", "?"))} / '
        f'{_e(summary.get("n_repaired", "?"))} (status {"detected" if summary.get("status_detected") else "given"})</td></tr>',
        "</tbody></table>",
    ]
    msgs = summary.get("messages") or []
    parts.append("<h2>Messages</h2>")
    parts.append("<ul class=\"msg\">" + "".join(f"<li>{_e(m)}</li>" for m in msgs) + "</ul>"
                 if msgs else "<p class=\"sub\">No messages.</p>")
    parts.append("<h2>Sections</h2><p class=\"sub\">Density verdict: measured points m on the "
                 "defect's part against the paper's window m_min..m_max (section 4). Residual: the "
                 f"largest distance of the final curve from the measured points, flagged above "
                 f"{RESIDUAL_FLAG:g} mm. Uncertainty: the largest distance between the repairs "
                 "from below and from above.</p>")
    parts.append(_sections_table(outputs, summary, error))
    if error:
        parts.append("<h2>Error against the design</h2>")
        parts.append(_error_block(error, figures))
    elif "repaired_sections" in figures:
        parts.append("<h2>Repaired sections</h2><p class=\"sub\">No design compared yet "
                     "(<code>bladerepair compare DIR --design DESIGN</code> adds the error map)."
                     "</p>")
        parts.append(f"<figure>{_img(figures['repaired_sections'], 'repaired sections')}"
                     "<figcaption>Repaired sections: curve (repaired stretch in red), measured "
                     "points, reference section (grey).</figcaption></figure>")
    parts.append("<h2>3D view</h2>")
    if viewer is not None:
        data = json.dumps(viewer, separators=(",", ":")).replace("</", "<\\/")
        parts.append(
            '<div id="viewer"><div class="bar">colour: <select id="field"></select> '
            '<label><input type="checkbox" id="showpts" checked> measured points</label></div>'
            '<canvas id="view" width="1100" height="520"></canvas>'
            '<div id="legend"><div class="grad" id="grad"></div><span id="legend-text"></span></div>'
            f"</div><p class=\"sub\">{_e(viewer_note)}</p>"
            f'<script type="application/json" id="surface-data">{data}</script>'
            f"<script>{_VIEWER_JS}</script>")
    else:
        parts.append(f"<p class=\"sub\">{_e(viewer_note or 'No surface to show.')}</p>")
    parts.append("<h2>Timings</h2>")
    parts.append(_timings_table(summary, error))
    if notes:
        parts.append("<h2>Notes</h2><ul class=\"msg\">" + "".join(f"<li>{_e(n)}</li>" for n in notes)
                     + "</ul>")
    if files:
        parts.append("<h2>Files</h2><p class=\"sub\">" + ", ".join(f"<code>{_e(f)}</code>" for f in files)
                     + "</p>")
    parts.append("</main></body></html>\n")
    return "".join(parts)
