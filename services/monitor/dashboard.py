"""The small live dashboard page: costmap, reliability overlay and an end-to-end latency chart."""

DASHBOARD_HTML = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>glareguard monitor</title>
<style>
 body{font-family:system-ui,sans-serif;margin:1rem;background:#f5f6f8;color:#222}
 .row{display:flex;gap:1rem;flex-wrap:wrap;align-items:flex-start}
 .card{background:#fff;border-radius:8px;padding:.8rem;box-shadow:0 1px 3px #0002}
 .ok{color:#087f23}.degraded{color:#b71c1c}
 img{image-rendering:pixelated;max-width:480px}
 td{padding:0 .6rem}
</style></head><body>
<h1>glareguard <span id="status">…</span></h1>
<div class="row">
 <div class="card"><h3>Costmap</h3><img id="costmap" alt="costmap"><div id="cminfo"></div></div>
 <div class="card"><h3>Reliability</h3><img id="rel" alt="reliability" style="width:424px"></div>
 <div class="card"><h3>Services</h3><table id="services"></table>
  <p>slow-down: <b id="slow">?</b> (ratio <span id="ratio">?</span>)</p>
  <h3>End-to-end latency (ms)</h3><canvas id="chart" width="420" height="160"></canvas>
  <p>p50 <span id="p50">?</span> · p99 <span id="p99">?</span></p></div>
</div>
<p><a href="/docs">API docs</a> · <a href="/metrics">metrics</a> · <a href="/health">health</a> · <a href="/robots">robots</a></p>
<script>
const robot=new URLSearchParams(location.search).get("robot");const rq=robot?"robot="+encodeURIComponent(robot):"";
const hist=[];const fmt=v=>v==null?"–":v.toFixed(1);
function draw(){const c=document.getElementById("chart"),g=c.getContext("2d");g.clearRect(0,0,c.width,c.height);
 const max=Math.max(40,...hist.map(h=>h[1]||0));g.strokeStyle="#999";g.strokeRect(0,0,c.width,c.height);
 [[0,"#1565c0"],[1,"#c62828"]].forEach(([i,col])=>{g.strokeStyle=col;g.beginPath();
  hist.forEach((h,k)=>{const x=k*c.width/120,y=c.height-(h[i]||0)/max*c.height;k?g.lineTo(x,y):g.moveTo(x,y)});g.stroke();});}
const es=new EventSource("/events"+(rq?"?"+rq:""));
es.addEventListener("status",ev=>{const d=JSON.parse(ev.data);const s=document.getElementById("status");
 s.textContent=d.robot_id+": "+d.status+(d.fallback?" (fallback)":"");s.className=d.status;
 document.getElementById("services").innerHTML=Object.entries(d.services).map(([n,e])=>
  `<tr><td>${n}</td><td class="${e.healthy?"ok":"degraded"}">${e.healthy?"healthy":"unhealthy"}</td><td>${e.state??"–"}</td></tr>`).join("");
 document.getElementById("slow").textContent=d.slowdown_active==null?"unknown":(d.slowdown_active?"ACTIVE":"off");
 document.getElementById("ratio").textContent=fmt(d.ratio);
 document.getElementById("p50").textContent=fmt(d.e2e_p50_ms);document.getElementById("p99").textContent=fmt(d.e2e_p99_ms);
 hist.push([d.e2e_p50_ms,d.e2e_p99_ms]);if(hist.length>120)hist.shift();draw();
 const t=Date.now();document.getElementById("costmap").src="/costmap.png?t="+t+(rq?"&"+rq:"");document.getElementById("rel").src="/reliability.png?t="+t+(rq?"&"+rq:"");
 document.getElementById("cminfo").textContent=d.costmap_seq==null?"no costmap yet":"seq "+d.costmap_seq;});
</script></body></html>
"""
