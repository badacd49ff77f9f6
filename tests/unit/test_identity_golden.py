"""Golden identity of every job in jobs/: the spec hash, the task count, a few task ids with
their seeds, the first task's frame schedule, segment length and series period.

Existing run folders depend on all of these (the hash is kept in ``job.json``, a task's file
is named by its id, its results come from its seeds): the literals were recorded with the code
before the job fields were declared in ``spvmpi.ensemble.fields`` and jobspec was split
(commit cf950e7), and no refactor may change them. A deliberate change of an identity rule must
bump ``identity.FOLDER_FORMAT`` and re-record them. These are the values of seed rule 3, which
run folders of format 3 keep (``runfolder.for_folder``); rule 4's are pinned in
tests/unit/test_identity_seed_rule.py.
"""
from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

import pytest

from spvmpi.ensemble import identity, jobspec
from spvmpi.refine import onset
from spvmpi.refine import run as refine_run

ROOT = Path(__file__).resolve().parents[2]

#: job -> (spec hash, tasks, (frames of the first task, sha256[:16] of its comma-joined frame
#: steps, its segment_steps, its series_every), ((task id, initial-position seed, first word of
#: the dynamics stream) of the first, middle and last task))
GOLDEN = {
    # the demo job itself changed (issue 26: it asks for msd_theta and alpha2, so it stores the θ
    # frames its figures, export and pictures need): a new hash, the same ids, seeds and frames
    "jobs/demo.toml": ("f0f8f6cdd978bc288556addc9a5f78cac88ea30920ff5096b0b71d71b1913f64", 32, (143, "229d45659d6fd381", 32768, 32), (
        ("N100_p0=3.2_J=0_r0", 14484325740363139180, 2653157282),
        ("N100_p0=3.8_J=0_r0", 15074277177665046497, 739088415),
        ("N100_p0=4.1_J=4_r1", 9035974006271028466, 3202072596),
    )),
    "jobs/paper/cage_lifetime.toml": ("c0d48b417bac55c29ef7f1241b54766499dc32a5b6ea4c6dcde6a32d4cb0a53e", 42, (186, "e3d75f51b3f2dce3", 480000, 64), (
        ("N400_p0=3.5_J=0_r0", 18082715751565663713, 4284206505),
        ("N400_p0=4_J=0_r1", 3635805585380355168, 973900219),
        ("N400_p0=4.5_J=0_r1", 2440018039068694187, 4003980023),
    )),
    "jobs/paper/displacement_maps.toml": ("8bc609346fa6f324f81526c2e4dd1c63bf421518b6b83941bcbbdc048391219a", 20, (7, "6af84ff5cd3c5e2b", 39183, 64), (
        ("N4900_p0=3.75_J=0_r0", 9087272732929441609, 981133798),
        ("N4900_p0=3.75_J=2_r0", 2557664171908774759, 151951505),
        ("N4900_p0=3.75_J=2_r9", 8758201829397727515, 2322555966),
    )),
    "jobs/paper/dt_N100_dt0p005.toml": ("85c80041a9f61847c191925bda88d21121c2fedaddb6c7948a1c2485940bdaf9", 54, (314, "baa4a1a698ffc7a0", 1920000, 32), (
        ("N100_p0=2.9_J=0_r0", 16349934812461823190, 236781820),
        ("N100_p0=3.5_J=0_r0", 17633739378610372433, 904400565),
        ("N100_p0=4.1_J=4_r0", 3311857525199744513, 2049768016),
    )),
    "jobs/paper/dt_N100_dt0p01.toml": ("002f48dc5fc2fa718c369e5d96adb923c0f0a0ca6fa034182bc873e099ee8d04", 54, (298, "3c0c4a2e476d5a6e", 1920000, 32), (
        ("N100_p0=2.9_J=0_r0", 16349934812461823190, 236781820),
        ("N100_p0=3.5_J=0_r0", 17633739378610372433, 904400565),
        ("N100_p0=4.1_J=4_r0", 3311857525199744513, 2049768016),
    )),
    "jobs/paper/finite_size.toml": ("d5357dd1555639e7345df92d9c01cd277930bb684a7567aa5fea0edf5940abf7", 544, (0, "e3b0c44298fc1c14", 1920000, 32), (
        ("N100_p0=3.1_J=0_r0", 4977564180663224491, 1853566176),
        ("N400_p0=3.1_J=0_r0", 18018687556096970804, 106640325),
        ("N900_p0=3.7_J=4_r3", 13650225370193052471, 3810375222),
    )),
    "jobs/paper/fss_liquid_p3p7_Dr0p5.toml": ("74c6db46cd2e4061c995aa488cd6923839b5172b2d46c800a68a7ea440a53429", 21, (298, "3c0c4a2e476d5a6e", 1920000, 32), (
        ("N100_p0=3.7_J=0.3_r0", 9634582468147446479, 538034655),
        ("N400_p0=3.7_J=1.65_r0", 17241180265207909507, 687414390),
        ("N900_p0=3.7_J=3_r0", 1462753003681749717, 3398493520),
    )),
    "jobs/paper/fss_solid_p2p9_Dr0p5.toml": ("b410af716d551d41716620c034a3195881f022075d7ab534b546dc324f69d910", 21, (298, "3c0c4a2e476d5a6e", 1920000, 32), (
        ("N100_p0=2.9_J=0.2_r0", 17653521577953566300, 1268483853),
        ("N400_p0=2.9_J=0.7_r0", 9465651925193283266, 4193281762),
        ("N900_p0=2.9_J=1.2_r0", 12117879907678271464, 3094340287),
    )),
    "jobs/paper/fss_solid_p3p0_Dr0p5.toml": ("b3af3eac4e676aa376a27cc4f464e62bc9d1ed7c4c1aa05c876379747cf4c290", 21, (298, "3c0c4a2e476d5a6e", 1920000, 32), (
        ("N100_p0=3_J=0.2_r0", 1272723372271505372, 397668200),
        ("N400_p0=3_J=0.7_r0", 360130021953601625, 2065647268),
        ("N900_p0=3_J=1.2_r0", 1371423590579852570, 3215292658),
    )),
    "jobs/paper/fss_solid_p3p1_Dr0p25.toml": ("6abfbcb27e349640c7fc7aa824777c1ef20e28856d06320ef4149de7b371e37b", 21, (298, "3c0c4a2e476d5a6e", 1920000, 32), (
        ("N100_p0=3.1_J=0_Dr=0.25_r0", 15501813495627425860, 3458211185),
        ("N400_p0=3.1_J=0.4_Dr=0.25_r0", 6092775729424143193, 3813006219),
        ("N900_p0=3.1_J=0.8_Dr=0.25_r0", 17580959283836531665, 1821474195),
    )),
    "jobs/paper/fss_solid_p3p1_Dr0p5.toml": ("5b8017bbf4d8dc6a015b0b548241de764588a0f30a781cdf4939ec9277b26418", 42, (298, "3c0c4a2e476d5a6e", 1920000, 32), (
        ("N100_p0=3.1_J=0.2_r0", 4679134520064771727, 4235868924),
        ("N900_p0=3.1_J=0.2_r0", 16251619832435860027, 3110744726),
        ("N4900_p0=3.1_J=1.2_r0", 634562763472428786, 273311119),
    )),
    "jobs/paper/fss_solid_p3p1_Dr1p0.toml": ("14a1b68a8456b80484e672894cc0e3fd141cb1e6fcf43866ed4277c3adee9e8b", 21, (298, "3c0c4a2e476d5a6e", 1920000, 32), (
        ("N100_p0=3.1_J=0.5_Dr=1_r0", 9791876909103490705, 58250058),
        ("N400_p0=3.1_J=1.75_Dr=1_r0", 472937089703287906, 1062367468),
        ("N900_p0=3.1_J=3_Dr=1_r0", 7476122551314867457, 3418976665),
    )),
    "jobs/paper/gas_N400.toml": ("84c5c7a476aaf9378a3b5258e3178189ba25bbdc26147e1cc8d89667b38efe76", 12, (0, "e3b0c44298fc1c14", 480000, 32), (
        ("N400_p0=4.2_J=0_r0", 11459942113383723147, 2053472009),
        ("N400_p0=4.4_J=0_r2", 9159906498038498945, 3470069701),
        ("N400_p0=4.6_J=0_r3", 14605883801611712668, 602534820),
    )),
    "jobs/paper/lines_N400.toml": ("14057b9ad2ffbd4d48a9467575c4315801e90e0b6855024bbc8eb77c0af17313", 171, (298, "3c0c4a2e476d5a6e", 480000, 32), (
        ("N400_p0=2.9_J=0_r0", 1944317300207371960, 2131310401),
        ("N400_p0=3.5_J=3.5_r0", 3297979233389307508, 2801696833),
        ("N400_p0=4.1_J=8_r0", 436687430632617701, 145177407),
    )),
    "jobs/paper/lines_N400_Dr0p25.toml": ("0dfb02e6e9ceaaf86dfbc3d2e620d22a9661eb99c139b4303aadf62264635d91", 34, (0, "e3b0c44298fc1c14", 480000, 32), (
        ("N400_p0=3.1_J=0_Dr=0.25_r0", 11282282690346273989, 1491617692),
        ("N400_p0=3.7_J=0_Dr=0.25_r0", 8997392591307599093, 3077553785),
        ("N400_p0=3.7_J=1_Dr=0.25_r0", 6627328445889401260, 3974057344),
    )),
    "jobs/paper/lines_N400_Dr1p0.toml": ("0dfb02e6e9ceaaf86dfbc3d2e620d22a9661eb99c139b4303aadf62264635d91", 34, (0, "e3b0c44298fc1c14", 480000, 32), (
        ("N400_p0=3.1_J=0_Dr=1_r0", 4739310277943238671, 2689921638),
        ("N400_p0=3.7_J=0_Dr=1_r0", 5429199498617746315, 1961585863),
        ("N400_p0=3.7_J=8_Dr=1_r0", 5502581072794221477, 490701178),
    )),
    "jobs/paper/msd_J2.toml": ("04cd18e7f052db89e50fd99c1c9503d7ed1c3a9bac53873f66a8cc63e9a8a758", 26, (415, "e780f821d0876e8f", 480000, 64), (
        ("N400_p0=3.4_J=2_r0", 6913759204822643733, 1846651341),
        ("N400_p0=3.7_J=2_r1", 7906361907853471575, 587048830),
        ("N400_p0=4_J=2_r1", 12299703931059643744, 1049389596),
    )),
    "jobs/paper/msd_theta_chi4.toml": ("be3bc48f930fb383a3d06dcd471581b1be5b07424da901bf2ccae4bf8af47f23", 56, (367, "c4241032d07240cf", 480000, 64), (
        ("N400_p0=3_J=0_r0", 12520275527557893356, 3799324720),
        ("N400_p0=3.3_J=2_r0", 13353151152043075463, 806545274),
        ("N400_p0=3.8_J=2_r3", 10288472109973635175, 1045261179),
    )),
    "jobs/paper/onset_solid_N100.toml": ("68fd70ffe1019947f4b14ac6cb3e61c9d497297bf34679e70c78a42eb07767d8", 9, (298, "3c0c4a2e476d5a6e", 1920000, 32), (
        ("N100_p0=3.1_J=0_r0", 4977564180663224491, 1853566176),
        ("N100_p0=3.1_J=2_r0", 10607836273980935458, 2298159497),
        ("N100_p0=3.1_J=4_r0", 13139590602325070896, 210319471),
    )),
    "jobs/paper/onset_solid_N256.toml": ("68fd70ffe1019947f4b14ac6cb3e61c9d497297bf34679e70c78a42eb07767d8", 9, (298, "3c0c4a2e476d5a6e", 750000, 32), (
        ("N256_p0=3.1_J=0_r0", 9460924108719990410, 2160112164),
        ("N256_p0=3.1_J=2_r0", 5181273722552038945, 789438872),
        ("N256_p0=3.1_J=4_r0", 4171585731742110364, 1731355904),
    )),
    "jobs/paper/onset_solid_N400.toml": ("68fd70ffe1019947f4b14ac6cb3e61c9d497297bf34679e70c78a42eb07767d8", 9, (298, "3c0c4a2e476d5a6e", 480000, 32), (
        ("N400_p0=3.1_J=0_r0", 18018687556096970804, 106640325),
        ("N400_p0=3.1_J=2_r0", 9169448553934122001, 794411021),
        ("N400_p0=3.1_J=4_r0", 393623314674914355, 4040767129),
    )),
    "jobs/paper/onset_solid_N900.toml": ("68fd70ffe1019947f4b14ac6cb3e61c9d497297bf34679e70c78a42eb07767d8", 9, (298, "3c0c4a2e476d5a6e", 213333, 32), (
        ("N900_p0=3.1_J=0_r0", 12592228926117411415, 2106019843),
        ("N900_p0=3.1_J=2_r0", 4390283954963854035, 2159015386),
        ("N900_p0=3.1_J=4_r0", 10505870370441574498, 2139583344),
    )),
    "jobs/paper/phase_diagram.toml": ("14057b9ad2ffbd4d48a9467575c4315801e90e0b6855024bbc8eb77c0af17313", 1408, (298, "3c0c4a2e476d5a6e", 480000, 32), (
        ("N400_p0=2.9_J=0_r0", 1944317300207371960, 2131310401),
        ("N400_p0=3.519354838709677_J=0_r0", 2144234436047034742, 2514537817),
        ("N400_p0=4.1_J=8_r1", 7887182266170664117, 1617777981),
    )),
    "jobs/reduced/finite_size.toml": ("3fc3aa5922b7fa8ab784dde6979eee54c69df96aef66aa0d540cbd8b7148f0bc", 108, (0, "e3b0c44298fc1c14", 1920000, 16), (
        ("N100_p0=3.1_J=0_r0", 4977564180663224491, 1853566176),
        ("N256_p0=3.1_J=0_r0", 9460924108719990410, 2160112164),
        ("N256_p0=3.7_J=4_r2", 11631922478523037754, 3082552470),
    )),
    "jobs/reduced/phase.toml": ("16583f39e38ad77895045dd3f29490ae2a1d92b3a90888ce444c9321963be466", 220, (143, "229d45659d6fd381", 1920000, 16), (
        ("N100_p0=3_J=0_r0", 3562370394444223083, 3215165644),
        ("N100_p0=3.7_J=1_r0", 7525855017410319685, 2270084681),
        ("N100_p0=4.4_J=8_r1", 493052608053448140, 1208636016),
    )),
    "jobs/reduced/refine_N64.toml": ("5286be87eb0cc65460c1e9a21b03b6773b9456b306451c9622b5f2a88456f29d", 9, (41, "73512136ff6adac5", 3000000, 10), (
        ("N64_p0=2.4_J=0_r0", 11074178255313351769, 4282698942),
        ("N64_p0=3.3_J=1_r0", 4624632259872001841, 1436934604),
        ("N64_p0=4.2_J=4_r0", 15824444940021074079, 1251099483),
    )),
    # issue 24: the melting dip, the replication of lines_N400 and the independent dt pair
    "jobs/paper/dt_grid_N100_dt0p005.toml": ("9b02f00281d4d52181d05d14902cf5557c0287b8d76c1bab55dddd83c1080683", 52, (314, "baa4a1a698ffc7a0", 1920000, 32), (
        ("N100_p0=3.1_J=0_r0", 960209277174829060, 356743614),
        ("N100_p0=3.1_J=1_r2", 6763128404386678837, 1468313964),
        ("N100_p0=3.1_J=4_r3", 902657037307392472, 2061774853),
    )),
    "jobs/paper/dt_grid_N100_dt0p01.toml": ("2143550f9e12771773c1b6690b6678584186ac6c1d6df45b3fb56e0ade7b623c", 52, (298, "3c0c4a2e476d5a6e", 1920000, 32), (
        ("N100_p0=3.1_J=0_r0", 960209277174829060, 356743614),
        ("N100_p0=3.1_J=1_r2", 6763128404386678837, 1468313964),
        ("N100_p0=3.1_J=4_r3", 902657037307392472, 2061774853),
    )),
    "jobs/paper/lines_N400_replica.toml": ("2840de4497e7d5c90eaf0a500d8bb959a28ab16818922898450778cf5893c5a2", 234, (298, "3c0c4a2e476d5a6e", 480000, 32), (
        ("N400_p0=3.05_J=0_r0", 5734458736185874392, 3158104607),
        ("N400_p0=3.65_J=3.75_r0", 15098232760951784922, 3065908175),
        ("N400_p0=4.25_J=8.25_r0", 14794709345634246768, 2801323299),
    )),
    "jobs/paper/melting_dip_N400.toml": ("9bff891d3190376705c6502551ad5467d10a95743fb9173c0b2b07b691a63da9", 35, (298, "3c0c4a2e476d5a6e", 480000, 32), (
        ("N400_p0=3.05_J=0_r0", 1049207621593116919, 173746003),
        ("N400_p0=3.275_J=0.5_r0", 3871359045948598670, 3365156283),
        ("N400_p0=3.5_J=1_r0", 8154675810256393350, 3995031955),
    )),
    "jobs/paper/melting_dip_N900.toml": ("2df2b845fbe05164d4dab432f2d104dcf6338f653401eef986431535878ff096", 35, (298, "3c0c4a2e476d5a6e", 213333, 32), (
        ("N900_p0=3.05_J=0_r0", 10321015757440111618, 2215459799),
        ("N900_p0=3.275_J=0.5_r0", 18171517570227616638, 435176438),
        ("N900_p0=3.5_J=1_r0", 9424896608923919636, 1225246593),
    )),
    "jobs/test_tiny.toml": ("f5a3442e2323b1ace850d43d2cbfb5e34536c5740879931f61e75ab598c62c9e", 16, (23, "c3d93911ee97fb50", 64, 5), (
        ("N16_p0=3.7_J=0_r0", 4754542082670228250, 2443317545),
        ("N25_p0=3.7_J=0_r0", 1454558696637618159, 2949918622),
        ("N25_p0=3.9_J=1_r1", 4426543388551738426, 3340337754),
    )),
}


def _spec(rel: str) -> jobspec.JobSpec:
    """The job as it runs into an existing run folder of format 3 (seed rule 3)."""
    path = str(ROOT / rel)
    if not refine_run.is_refine_job(path):
        spec = jobspec.load(path)
    elif onset.is_onset_table(jobspec.read_toml(path)["refine"]):
        spec = onset.load(path)[0]
    else:
        spec = refine_run.load(path)[0]
    return dataclasses.replace(spec, seed_rule=3)


def test_every_job_is_pinned():
    jobs = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "jobs").rglob("*.toml"))
    assert jobs == sorted(GOLDEN), "a job file was added or removed: pin it in GOLDEN"


@pytest.mark.parametrize("rel", sorted(GOLDEN))
def test_identity_unchanged(rel):
    digest, n_tasks, (n_frames, frames_sha, segment, series_every), sample = GOLDEN[rel]
    spec = _spec(rel)
    assert 3 in identity.READABLE_FORMATS
    assert jobspec.spec_hash(spec) == digest
    tasks = jobspec.expand(spec)
    assert len(tasks) == n_tasks
    for task, (task_id, init_seed, first_word) in zip((tasks[0], tasks[len(tasks) // 2], tasks[-1]), sample):
        init, dyn = task.seeds()
        assert (task.task_id, init, int(dyn.generate_state(1)[0])) == (task_id, init_seed, first_word)
    t0 = tasks[0]
    steps = ",".join(map(str, t0.frame_steps)).encode()
    assert (len(t0.frame_steps), hashlib.sha256(steps).hexdigest()[:16], t0.segment_steps,
            t0.series_every) == (n_frames, frames_sha, segment, series_every)
