#!/usr/bin/env bats
# proj-pattern: usage, the pattern set it writes, reproducibility, bad input.

load test_helper

small=(--projector 320x240 --roi 40,30,200,160 --spacing 7 --dot-spacing 24)

@test "--help teaches and exits 0; --version names the tool" {
  run proj-pattern --help
  assert_success
  assert_output --partial "Usage: proj-pattern"
  assert_output --partial "--spacing"
  assert_output --partial "Examples:"
  run proj-pattern --version
  assert_success
  assert_output --regexp "^proj-pattern \(translucent\) [0-9]+\.[0-9]+\.[0-9]+$"
}

# bats test_tags=bad-input
@test "bad arguments are usage errors (exit 2) that name the option" {
  for bad in "--spacing abc" "--spacing 1.5x" "--spacing 99999999999" "--projector 12" \
             "--roi 1,2,3" "--seed -1" "--threads x" "--bogus"; do
    run proj-pattern $bad -o p
    assert_failure 2
    assert_output --regexp "^proj-pattern: error: "
  done
  run proj-pattern --spacing abc -o p
  assert_output --partial "--spacing: 'abc' is not a whole number"
  assert_not_exist p/patterns.json
}

@test "writes every pattern with a valid manifest" {
  run proj-pattern "${small[@]}" -o p
  assert_success
  assert_file_exist p/patterns.json
  validate p/patterns.json
  # 49 grid + 4 dots + white + black
  [ "$(ls p/*.png | wc -l)" -eq 55 ]
  run /usr/bin/python3 - <<'PY'
import json
m = json.load(open("p/patterns.json"))
assert m["schema"] == "patterns/1"
assert len(m["patterns"]) == 55 and len(m["outputs"]) == 55
assert sorted(p["order"] for p in m["patterns"]) == list(range(55))
assert {p["kind"] for p in m["patterns"]} == {"black", "white", "dots", "grid"}
assert m["params"]["spacing"] == 7 and m["params"]["seed"] == 1
assert m["roi"] == [40, 30, 200, 160]
PY
  assert_success
}

@test "same arguments and seed give byte-identical files; restat keeps them" {
  proj-pattern "${small[@]}" -o a
  proj-pattern "${small[@]}" -o b
  for f in a/*.png; do cmp "$f" "b/$(basename "$f")"; done
  # The manifests differ only in the output path recorded in params and command.
  touch -d '2020-01-01' a/*
  proj-pattern "${small[@]}" -o a --overwrite
  [ "$(stat -c %Y a/grid-0-0.png)" = "$(date -d 2020-01-01 +%s)" ]
  proj-pattern "${small[@]}" -o c --seed 9
  run /usr/bin/python3 -c "
import json
a = [p['id'] for p in json.load(open('a/patterns.json'))['patterns']]
c = [p['id'] for p in json.load(open('c/patterns.json'))['patterns']]
assert sorted(a) == sorted(c) and a != c"
  assert_success
}

@test "an existing pattern set is kept unless --overwrite" {
  proj-pattern "${small[@]}" -o p
  cp p/patterns.json before.json
  run proj-pattern "${small[@]}" --spacing 5 -o p
  assert_failure 2
  assert_output --partial "already holds a pattern set; pass --overwrite"
  cmp p/patterns.json before.json
  run proj-pattern "${small[@]}" --spacing 5 -o p --overwrite
  assert_success
  # 25 grid patterns now: the 49 old grid files are replaced, not left behind.
  [ "$(ls p/*.png | wc -l)" -eq 31 ]
}

# bats test_tags=bad-input
@test "impossible geometry: clear errors, no output" {
  run proj-pattern --projector 320x240 --spacing 0 -o p
  assert_failure 2
  assert_output --partial "--spacing: 0 is out of range"
  run proj-pattern --projector 320x240 --roi 0,0,100,50 --spacing 60 --dot-spacing 11 --dot-radius 1 -o p
  assert_failure 2
  assert_output --partial "larger than the ROI"
  run proj-pattern --projector 320x240 --roi 300,200,100,100 -o p
  assert_failure 2
  assert_output --partial "outside the 320x240 projector"
  assert_not_exist p
}

# bats test_tags=bad-input
@test "--params reads options from JSON; bad files are clear errors" {
  echo '{"projector": "320x240", "roi": "40,30,200,160", "spacing": 7, "dot-spacing": 24}' > params.json
  run proj-pattern --params params.json -o p
  assert_success
  run /usr/bin/python3 -c "
import json; m = json.load(open('p/patterns.json'))
assert m['params']['spacing'] == 7
assert m['inputs'][0]['path'] == 'params.json'"
  assert_success
  echo '{"spacing": ' > broken.json
  run proj-pattern --params broken.json -o q
  assert_failure 2
  assert_output --partial "not valid JSON"
  echo '{"spacnig": 7}' > typo.json
  run proj-pattern --params typo.json -o q
  assert_failure 2
  assert_output --partial "spacnig"
  run proj-pattern --params p/patterns.json -o p --overwrite
  assert_failure 2
}

# bats test_tags=bad-input
@test "output equal to an input is refused" {
  mkdir p
  echo '{"projector": "320x240", "roi": "40,30,200,160", "spacing": 7, "dot-spacing": 24}' > p/patterns.json
  run proj-pattern --params p/patterns.json -o p --overwrite
  assert_failure 2
  assert_output --partial "is also an input"
}

# bats test_tags=bad-input
@test "unwritable output folder is a clear error" {
  echo "a file" > notadir
  run proj-pattern "${small[@]}" -o notadir/p
  assert_failure 1
  assert_output --regexp "^proj-pattern: error: cannot create output folder 'notadir/p'"
  run proj-pattern "${small[@]}" -o /proc/translucent-test
  assert_failure 1
  assert_output --partial "proj-pattern: error:"
}

@test "killed mid-run: the old set stays whole" {
  proj-pattern "${small[@]}" -o p
  cp -r p before
  # A big set takes long enough to be killed while encoding.
  proj-pattern --projector 1920x1080 --spacing 40 -o p --overwrite --threads 1 &
  pid=$!
  sleep 0.3
  kill -9 "$pid" || true
  wait "$pid" || true
  diff -r before p
  [ -z "$(find p -name '.*tmp*')" ]
}

@test "killed at any moment (SIGKILL in a loop): the old set or the new one, whole" {
  proj-pattern "${small[@]}" -o p
  # Odd runs write 25 grid patterns, even ones 49.
  write() { exec proj-pattern "${small[@]}" --spacing $(( $1 % 2 ? 5 : 7 )) -o p --overwrite -q; }
  sigkill_loop 30 200 "assert_whole_set p/patterns.json" write
  proj-pattern "${small[@]}" -o p --overwrite -q
  assert_whole_set p/patterns.json
  # The killed runs' staging folders (hidden siblings of p) are swept by the next run.
  [ -z "$(find . -maxdepth 1 -name '.p.tmp-*')" ]
}

@test "--progress reports on stderr; --quiet prints nothing" {
  run proj-pattern "${small[@]}" -o p --progress
  assert_success
  assert_output --partial "proj-pattern: 100%"
  run proj-pattern "${small[@]}" -o q --quiet
  assert_success
  assert_output ""
}

@test "--multiplex hadamard: mux patterns lighting half a group each, the code in patterns.json" {
  run proj-pattern "${small[@]}" --multiplex hadamard --group 7 -o p
  assert_success
  validate p/patterns.json
  # 49 offsets in seven groups of seven: 49 mux patterns to show; the grid still listed.
  [[ $(ls p/mux-*.png | wc -l) == 49 && $(ls p/grid-*.png | wc -l) == 49 ]] || false
  [[ $(jq '.stats.mux' p/patterns.json) == 49 && $(jq '.multiplex.groups | length' p/patterns.json) == 7 ]] || false
  [[ $(jq -c '.multiplex.groups[0].matrix[0]' p/patterns.json) == "[1,0,1,0,1,0,1]" ]] || false
  [[ $(jq '[.patterns[] | select(.kind == "grid" and .shown == false)] | length' p/patterns.json) == 49 ]] || false
  # A mux image lights exactly its offsets' pixels: 4 lattices of the 7 x 7 cell's points.
  run /usr/bin/python3 -c "
import json
from PIL import Image
m = json.load(open('p/patterns.json'))
mux = next(p for p in m['patterns'] if p['kind'] == 'mux')
lit = set()
for gid in mux['rule']['lit']:
    g = next(p for p in m['patterns'] if p['id'] == gid)['rule']
    for j in range(g['count'][1]):
        for i in range(g['count'][0]):
            lit.add((g['origin'][0] + i * g['step'], g['origin'][1] + j * g['step']))
img = Image.open('p/' + mux['file'])
on = {(x, y) for y in range(img.height) for x in range(img.width) if img.getpixel((x, y))}
assert on == lit and len(mux['rule']['lit']) == 4, (len(on), len(lit))"
  assert_success
  # Deterministic: the same seed gives the same bytes.
  proj-pattern "${small[@]}" --multiplex hadamard --group 7 -o q --quiet
  diff <(cd p && sha256sum *.png) <(cd q && sha256sum *.png)
}

# bats test_tags=bad-input
@test "--multiplex: an unknown code or a group that is no S-matrix size is a usage error" {
  run proj-pattern "${small[@]}" --multiplex walsh -o p
  assert_failure 2
  assert_output --partial "--multiplex"
  run proj-pattern "${small[@]}" --multiplex hadamard --group 8 -o p
  assert_failure 2
  assert_output --partial "2^k - 1"
  assert_not_exist p/patterns.json
}
