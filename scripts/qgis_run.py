"""Run qgis_process with the packaged plugin, as a user's shell would."""
import json
import os
import site
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PLUGIN = "neural_hillshade"


def qgis_environment(plugins_folder, profile_folder):
    """QGIS's own Python is the system one: the venv's packages (onnxruntime) go on PYTHONPATH."""
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen", QGIS_PLUGINPATH=plugins_folder,
               QGIS_CUSTOM_CONFIG_PATH=profile_folder, PROJ_DATA="/usr/share/proj")
    env["PYTHONPATH"] = os.pathsep.join(site.getsitepackages() + [env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def qgis_process(arguments, plugins_folder, profile_folder, check=True):
    """qgis_process.bin with the plugin enabled in a throwaway profile; returns the CompletedProcess."""
    env = qgis_environment(plugins_folder, profile_folder)
    if not os.path.isdir(profile_folder):
        os.makedirs(profile_folder)
        subprocess.run(["qgis_process.bin", "plugins", "enable", PLUGIN], env=env, check=True,
                       capture_output=True, text=True)
    done = subprocess.run(["qgis_process.bin", *arguments], env=env, capture_output=True, text=True)
    if check and done.returncode:
        sys.stderr.write(done.stdout + done.stderr)
        raise subprocess.CalledProcessError(done.returncode, done.args, done.stdout, done.stderr)
    return done


def shade(parameters, plugins_folder, profile_folder, check=True, algorithm="shade"):
    """Run neuralhillshade:shade (or another `algorithm` of the plugin) with {NAME: value}; returns
    (CompletedProcess, results or None)."""
    arguments = ["run", f"neuralhillshade:{algorithm}", "--json", "--"]
    arguments += [f"{name}={value}" for name, value in parameters.items()]
    done = qgis_process(arguments, plugins_folder, profile_folder, check)
    results = json.loads(done.stdout[done.stdout.index("{"):]) if done.returncode == 0 else None
    return done, results
