# ratio_table.py - Vulkan/OpenCL device-median ratios of several `daa bench` runs and the ms of
# the last: python3 ratio_table.py before-1=before-1 before-2=before-2 after-1=after-1 after-2=after-2
import json, sys
runs = [(a.split('=')[0], json.load(open(a.split('=')[1] + '/results.json'))) for a in sys.argv[1:]]
def key(r):
    p = r['params']
    ps = ''
    if r['kernel'] == 'fit': ps = 'refine=%d' % p.get('refine', 0)
    if r['kernel'] == 'flow': ps = '%s N=%d' % (p.get('variant'), p.get('iterations'))
    return (r['kernel'], r['type'], ps, r['size'])
order = {'morph': 0, 'select': 1, 'fit': 2, 'flow': 3, 'pipeline': 4}
names = {'morph': 'K1 morph w=2', 'select': 'K2 select', 'fit': 'K3 fit', 'flow': 'K4', 'pipeline': 'pipeline K1-K3'}
tables = []
for label, d in runs:
    t = {}
    for r in d['records']:
        if r.get('status') != 'ok': continue
        t.setdefault(key(r), {})[r['backend']] = r['device_ms']['median']
    tables.append((label, t))
keys = sorted(tables[0][1].keys(), key=lambda k: (order[k[0]], k[2], k[1], k[3]))
f = lambda x: '%.3g' % x if x < 1000 else '%.0f' % x
print('| kernel | type | size |' + ''.join(' ratio %s |' % l for l, _ in tables) + ' %s OpenCL ms | %s Vulkan ms |' % (tables[-1][0], tables[-1][0]))
print('|' + '---|' * (5 + len(tables)))
for k in keys:
    row = '| %s %s | %s | %s |' % (names[k[0]], k[2], k[1], k[3])
    for l, t in tables:
        v = t.get(k, {})
        o, w = v.get('opencl'), v.get('vulkan')
        row += ' %s |' % (('%.2f' % (w / o)) if o and w else '-')
    v = tables[-1][1].get(k, {})
    row += ' %s | %s |' % (f(v['opencl']) if 'opencl' in v else '-', f(v['vulkan']) if 'vulkan' in v else '-')
    print(row.replace('  |', ' |'))
