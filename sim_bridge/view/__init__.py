"""See the search: a live view of a run in the browser, and the replay of finished runs.

- :mod:`.frame`: what is shown of a step, as plain data (pure);
- :mod:`.record`: ``view.jsonl.gz``, the per-step recording every run writes;
- :mod:`.tap`: the per-step hook the runners call (record, and publish live frames);
- :mod:`.server`: the web server (aiohttp in a daemon thread), the page's endpoints;
- :mod:`.replay`: ``coopsearch view DIR``;
- ``static/view.html``: the page (one file, canvas drawing, no dependencies).

The server is imported only by a run that is watched, or by a replay.
"""
