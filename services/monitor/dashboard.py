"""The live dashboard page (static HTML fed by ``/events``): the robot's state and every reason for it
in a banner (red while degraded, saying why), the method in use, the gated share of the gate window
(and how many by a reused map), the effective slow-down beside fusion's own trigger, the costmap
(robot, legend, scale bar, UNGATED marking), the reliability overlay, the services and an end-to-end
latency chart.

A page that stops receiving events says so (the banner turns to "no data") instead of showing the last
state it saw. Text from the services (problems, details) is inserted as text, never as HTML.
"""

DASHBOARD_HTML = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>glareguard monitor</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>
 body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0;background:#eef0f3;color:#1b1f23}
 main{padding:12px 16px}
 #banner{padding:12px 18px;color:#fff;background:#616161}
 #banner.ok{background:#1b5e20}#banner.degraded{background:#b71c1c}#banner.nodata{background:#4a148c}
 #banner h1{margin:0;font-size:28px;letter-spacing:.3px}
 #banner .why{margin:6px 0 0;font-size:17px;font-weight:600}
 #banner ul{margin:6px 0 0 0;padding-left:22px;font-size:15px}
 .tiles{display:grid;grid-template-columns:repeat(auto-fit,minmax(190px,1fr));gap:10px;margin:12px 0}
 .tile{background:#fff;border-radius:8px;padding:8px 14px;box-shadow:0 1px 3px #0002;border-left:6px solid #9e9e9e}
 .tile .k{font-size:12px;text-transform:uppercase;color:#555;letter-spacing:.5px}
 .tile .v{font-size:22px;font-weight:700;margin-top:2px;overflow-wrap:anywhere}
 .tile .s{font-size:13px;color:#444;margin-top:2px;max-width:260px}
 .tile.good{border-left-color:#2e7d32}.tile.bad{border-left-color:#c62828}.tile.bad .v{color:#b71c1c}
 .row{display:flex;gap:12px;flex-wrap:wrap;align-items:flex-start}
 .col{display:flex;flex-direction:column;gap:12px}
 .card{background:#fff;border-radius:8px;padding:10px 12px;box-shadow:0 1px 3px #0002}
 .card h3{margin:0 0 6px;font-size:15px}
 img{image-rendering:pixelated;display:block}
 #costmap{max-width:650px}
 table{border-collapse:collapse;font-size:14px}td{padding:2px 10px 2px 0}
 .ok{color:#1b5e20;font-weight:600}.degraded{color:#b71c1c;font-weight:600}
 .small{font-size:12px;color:#555}
 a{color:#0d47a1}
</style></head><body>
<div id="banner"><h1 id="headline">connecting to the monitor…</h1><div class="why" id="why"></div><ul id="problems"></ul></div>
<main>
<div class="tiles">
 <div class="tile" id="t-method"><div class="k">fusion method (latest costmap)</div><div class="v" id="method">–</div><div class="s" id="method-s"></div></div>
 <div class="tile" id="t-gated"><div class="k">gated share, last <span id="win">1</span> s</div><div class="v" id="gated">–</div><div class="s" id="gated-s"></div></div>
 <div class="tile" id="t-slow"><div class="k">slow-down (effective)</div><div class="v" id="slow">–</div><div class="s" id="slow-s"></div></div>
 <div class="tile" id="t-trig"><div class="k">fusion's trigger</div><div class="v" id="trig">–</div><div class="s" id="trig-s"></div></div>
 <div class="tile" id="t-age"><div class="k">costmap age</div><div class="v" id="age">–</div><div class="s" id="age-s"></div></div>
 <div class="tile" id="t-lat"><div class="k">end-to-end latency</div><div class="v" id="lat">–</div><div class="s">p50 · p99 (ms), 10 s window</div></div>
</div>
<div class="row">
 <div class="card"><h3>Costmap <span class="small" id="cminfo"></span></h3><img id="costmap" alt="costmap (none yet)"></div>
 <div class="col">
  <div class="card"><h3>Reliability (DRM-Net) over the camera image</h3><img id="rel" alt="reliability (none yet)" style="width:424px">
   <div class="small">green reliable · red unreliable · darkened below tau_R</div></div>
  <div class="row">
   <div class="card"><h3>Services</h3><table id="services"></table></div>
   <div class="card"><h3>End-to-end latency (ms)</h3><canvas id="chart" width="300" height="120"></canvas>
    <div class="small"><span style="color:#1565c0">p50</span> · <span style="color:#c62828">p99</span></div></div>
  </div>
  <div class="card"><h3>Cameras</h3><table id="cameras"></table>
   <div class="small">newest costmap fresh or stale · gated share of the window's costmaps · age</div></div>
 </div>
</div>
<p class="small"><a href="/health">health</a> · <a href="/slowdown">slowdown</a> · <a href="/robots">robots</a> ·
 <a href="/metrics">metrics</a> · <a href="/docs">API docs</a> · updated <span id="updated">never</span></p>
</main>
<script>
const robot=new URLSearchParams(location.search).get("robot");const rq=robot?"robot="+encodeURIComponent(robot):"";
const LABEL={ungated_frames:"costmaps fused without the reliability gate",costmap_stale:"costmap stale",
 reliability_reused:"most costmaps gated by another frame's reliability map",
 no_costmap:"no costmap yet",service_missing:"a service is missing or silent",service_not_ok:"a service is not ok",
 fallback:"fusion in fallback (no reliability maps)",low_reliability:"low reliability (degraded sensing)",
 reliability_stale:"reliability maps stale",clear:"clear"};
const $=id=>document.getElementById(id);const lab=r=>LABEL[r]||r;
const fmt=(v,d=1)=>v==null?"–":Number(v).toFixed(d);
const hist=[];let last=0;const loading={};
// Load the next image off-screen and swap it in when complete: on a slow host a fetch can take longer
// than the event interval, and setting src again each time would abort every load.
function refresh(id,path){if(loading[id])return;loading[id]=true;const im=new Image();
 im.onload=()=>{$(id).src=im.src;loading[id]=false;};im.onerror=()=>{loading[id]=false;};
 im.src=path+"?t="+Date.now()+(rq?"&"+rq:"");}
function tile(id,good){$(id).className="tile "+(good==null?"":good?"good":"bad");}
function list(el,items){el.replaceChildren(...items.map(t=>{const li=document.createElement("li");li.textContent=t;return li;}));}
function draw(){const c=$("chart"),g=c.getContext("2d");g.clearRect(0,0,c.width,c.height);
 const max=1.25*Math.max(40,...hist.map(h=>h[1]||0));g.strokeStyle="#bbb";g.strokeRect(0,0,c.width,c.height);
 g.fillStyle="#777";g.font="11px sans-serif";g.fillText(max.toFixed(0)+" ms",4,12);
 [[0,"#1565c0"],[1,"#c62828"]].forEach(([i,col])=>{g.strokeStyle=col;g.lineWidth=2;g.beginPath();
  const n=Math.max(hist.length-1,30);hist.forEach((h,k)=>{const x=k*c.width/n,y=c.height-(h[i]||0)/max*c.height;k?g.lineTo(x,y):g.moveTo(x,y)});g.stroke();});}
function nodata(why){const b=$("banner");b.className="nodata";$("headline").textContent="NO DATA: "+why;
 $("why").textContent="the values below are old; treat the robot as degraded";list($("problems"),[]);}
function show(d){last=Date.now();const ok=d.status==="ok";
 $("banner").className=ok?"ok":"degraded";
 $("headline").textContent=d.robot_id+": "+(ok?"OK":"DEGRADED")+(d.effective_active?" · SLOW-DOWN ACTIVE":"");
 $("why").textContent=ok?"every check passes: costmaps gated by reliability, fresh, all services ok"
  :"why: "+d.reasons.map(lab).join(" · ");
 list($("problems"),ok?[]:d.problems);
 $("method").textContent=d.method??"none";
 tile("t-method",d.method==null?false:(d.gated!==false));
 $("method-s").textContent=d.method==null?"no costmap yet":(d.gated===false?"latest map UNGATED (no reliability gate)":"latest map gated"+(d.fallback?" · fallback":""));
 $("win").textContent=d.gate_window_s;
 const ungated=(d.reasons||[]).some(r=>r==="ungated_frames"||r==="reliability_reused");
 $("gated").textContent=d.gated_share==null?"–":Math.round(d.gated_share*100)+" %";tile("t-gated",d.gated_share==null?false:!ungated);
 $("gated-s").textContent=d.costmaps_in_window?((d.costmaps_in_window-d.ungated_in_window)+" of "+d.costmaps_in_window+" costmaps gated"
  +(d.reused_in_window?" · "+d.reused_in_window+" by a reused map (≤ "+fmt(d.max_reliability_offset_ms,0)+" ms apart)":"")):"no costmap in the window";
 $("slow").textContent=d.effective_active?"ACTIVE":"off";tile("t-slow",!d.effective_active);
 $("slow-s").textContent=d.effective_active?"because: "+d.effective_reasons.map(lab).join(" · "):"full speed allowed";
 $("trig").textContent=d.slowdown_active==null?"unknown":(d.slowdown_active?"active":"clear");
 tile("t-trig",d.slowdown_active==null?false:null);
 $("trig-s").textContent=d.slowdown_active==null?"no trigger received":
  ("reason "+d.slowdown_reason+" · ratio "+(d.ratio==null?"–":Number(d.ratio).toPrecision(2))+" · ungated "+(d.ungated_share==null?"–":Math.round(d.ungated_share*100)+" %"));
 $("age").textContent=d.costmap_age_s==null?"–":fmt(d.costmap_age_s,2)+" s";
 tile("t-age",d.costmap_age_s==null?false:!(d.reasons||[]).some(r=>r==="costmap_stale"||r==="no_costmap"));
 $("age-s").textContent=d.costmap_seq==null?"":"seq "+d.costmap_seq;
 $("lat").textContent=fmt(d.e2e_p50_ms)+" · "+fmt(d.e2e_p99_ms);tile("t-lat",null);
 $("services").replaceChildren(...Object.entries(d.services).map(([n,e])=>{const tr=document.createElement("tr");
  [[n,""],[e.healthy?"healthy":"unhealthy",e.healthy?"ok":"degraded"],[e.state??"–",""]].forEach(([t,c])=>{
   const td=document.createElement("td");td.textContent=t;if(c)td.className=c;tr.appendChild(td);});return tr;}));
 $("cameras").replaceChildren(...Object.entries(d.cameras||{}).map(([n,c])=>{const tr=document.createElement("tr");
  const gs=c.gated_share==null?"–":Math.round(c.gated_share*100)+" %";
  const rs=c.reused_in_window?" ("+c.reused_in_window+" reused)":"";
  [[n,""],[c.healthy?"fresh":"STALE",c.healthy?"ok":"degraded"],[gs+" of "+c.costmaps_in_window+rs,c.ungated_in_window?"degraded":""],
   [fmt(c.costmap_age_s,2)+" s",""]].forEach(([t,k])=>{const td=document.createElement("td");td.textContent=t;if(k)td.className=k;tr.appendChild(td);});return tr;}));
 hist.push([d.e2e_p50_ms,d.e2e_p99_ms]);if(hist.length>120)hist.shift();draw();
 if(d.costmap_seq!=null)refresh("costmap","/costmap.png");refresh("rel","/reliability.png");
 $("cminfo").textContent=d.costmap_seq==null?"no costmap yet":"seq "+d.costmap_seq+" · "+d.method;
 $("updated").textContent=new Date().toLocaleTimeString();}
// ?poll=MS polls one snapshot at a time instead of holding an event stream open (proxies that buffer
// streams; headless screenshots, whose virtual clock cannot advance while a stream is open).
const poll=Number(new URLSearchParams(location.search).get("poll")||0);
if(poll>0){const tick=()=>fetch("/events?limit=1"+(rq?"&"+rq:"")).then(r=>r.text())
  .then(t=>{const m=t.match(/^data: (.*)$/m);if(m)show(JSON.parse(m[1]));})
  .catch(()=>nodata("lost the connection to the monitor")).finally(()=>setTimeout(tick,poll));tick();}
else{const es=new EventSource("/events"+(rq?"?"+rq:""));
 es.addEventListener("status",ev=>show(JSON.parse(ev.data)));
 es.onerror=()=>{if(Date.now()-last>2000)nodata("lost the connection to the monitor");};}
setInterval(()=>{if(last&&Date.now()-last>3000)nodata("no update from the monitor for "+Math.round((Date.now()-last)/1000)+" s");},1000);
</script></body></html>
"""
