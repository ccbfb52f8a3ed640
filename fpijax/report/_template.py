"""The report's page: one Jinja2 template with its style inline (no stylesheet, font, script
or image from elsewhere, so the file opens offline and on a cluster's login node)."""

STYLE = """
:root { color-scheme: light; }
body { font: 15px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, sans-serif;
       margin: 0 auto; max-width: 1180px; padding: 1.5rem 2rem 3rem; color: #1b1f23; }
h1 { font-size: 1.6rem; margin: 0 0 .2rem; }
h2 { font-size: 1.2rem; margin: 2rem 0 .6rem; border-bottom: 1px solid #d0d7de;
     padding-bottom: .2rem; }
p.lead { color: #57606a; margin: .2rem 0 1rem; }
table { border-collapse: collapse; margin: .4rem 0 .8rem; font-variant-numeric: tabular-nums; }
th, td { padding: .25rem .6rem; border-bottom: 1px solid #e1e4e8; text-align: left;
         vertical-align: top; }
thead th { border-bottom: 2px solid #57606a; background: #f6f8fa; }
td.num, th.num { text-align: right; }
td.num { white-space: nowrap; }
table.result td:last-child { font-weight: 600; }
tr.borderline td:last-child { color: #9a6700; }
ul.notes { font-size: .9rem; color: #424a53; padding-left: 1.2rem; }
pre { background: #f6f8fa; border: 1px solid #d0d7de; border-radius: 6px; padding: .8rem;
      overflow-x: auto; font: 12.5px/1.4 ui-monospace, SFMono-Regular, Menlo, monospace; }
figure { margin: 1rem 0 1.5rem; }
figure img { max-width: 100%; height: auto; border: 1px solid #e1e4e8; }
figcaption { font-size: .9rem; color: #57606a; }
table.facts th { background: none; border-bottom: 1px solid #e1e4e8; font-weight: 600; }
footer { margin-top: 2.5rem; font-size: .85rem; color: #57606a; }
"""

TEMPLATE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{{ title }}</title>
<style>{{ style }}</style>
</head>
<body>
<header>
<h1>{{ title }}</h1>
{% if description %}<p class="lead">{{ description }}</p>{% endif %}
</header>

<section id="answer">
<h2>The answer</h2>
{% if grid %}
<table class="result">
<thead><tr>{% for cell in grid.head %}
<th{% if grid.numeric[loop.index0] %} class="num"{% endif %}>{{ cell }}</th>
{% endfor %}</tr></thead>
<tbody>
{% for row in grid.rows %}
<tr{% if "(borderline)" in row[-1] %} class="borderline"{% endif %}>
{% for cell in row %}
<td{% if grid.numeric[loop.index0] %} class="num"{% endif %}>{{ cell }}</td>
{% endfor %}</tr>
{% endfor %}</tbody>
</table>
{% endif %}
{% if notes %}<ul class="notes">
{% for note in notes %}<li>{{ note }}</li>{% endfor %}
</ul>{% endif %}
<pre class="table">{{ text }}</pre>
</section>

{% if figures %}
<section id="figures">
<h2>Figures</h2>
{% for fig in figures %}
<figure><img src="data:image/png;base64,{{ fig.data }}" alt="{{ fig.name }}"
 width="{{ fig.width }}" height="{{ fig.height }}">
<figcaption>{{ fig.name }}</figcaption></figure>
{% endfor %}
</section>
{% endif %}

{% if statuses %}
<section id="statuses">
<h2>Statuses and footnotes</h2>
<table class="facts">
{% for key, value in statuses %}<tr><th>{{ key }}</th><td>{{ value }}</td></tr>
{% endfor %}</table>
</section>
{% endif %}

<section id="config">
<h2>The config as run</h2>
<pre class="config">{{ config }}</pre>
</section>

<section id="provenance">
<h2>Provenance</h2>
<table class="facts">
{% for key, value in provenance %}<tr><th>{{ key }}</th><td>{{ value }}</td></tr>
{% endfor %}</table>
</section>

<section id="data">
<h2>The data</h2>
{% if data %}<details><summary>the result's to_dict(), as JSON ({{ data_size }})</summary>
<pre class="data">{{ data }}</pre></details>
{% else %}<p>{{ data_size }}</p>{% endif %}
</section>

<footer>Written by fpijax {{ version }} on {{ written }} from {{ source }}. This page is one
self-contained file: it loads nothing from elsewhere.</footer>
</body>
</html>
"""
