<!-- One bright light and many dim ones: a room lit by a ceiling panel, with 18
     small dim sphere lights along three walls: the case for picking lights by power
     (kestrel's default; `<string name="light_selection" value="uniform"/>` in the
     integrator, a kestrel parameter Mitsuba does not have, picks them as Mitsuba does). -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="res" value="96"/>
    <default name="hide" value="false"/>
    <integrator type="path">
        <integer name="max_depth" value="5"/>
        <boolean name="hide_emitters" value="$hide"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="70"/>
        <transform name="to_world"><lookat origin="0, 1.6, 2.9" target="0, 0.8, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/><rfilter type="box"/></film>
    </sensor>
    <bsdf type="diffuse" id="wall"><rgb name="reflectance" value="0.6"/></bsdf>
    <shape type="rectangle"><transform name="to_world"><scale value="3"/><rotate x="1" angle="-90"/></transform><ref id="wall"/></shape>
    <shape type="rectangle"><transform name="to_world"><scale value="3"/><rotate x="1" angle="90"/><translate y="3"/></transform><ref id="wall"/></shape>
    <shape type="rectangle"><transform name="to_world"><scale value="3"/><translate z="-3"/></transform><ref id="wall"/></shape>
    <shape type="rectangle"><transform name="to_world"><scale value="3"/><rotate y="1" angle="90"/><translate x="-3"/></transform><ref id="wall"/></shape>
    <shape type="rectangle"><transform name="to_world"><scale value="3"/><rotate y="1" angle="-90"/><translate x="3"/></transform><ref id="wall"/></shape>
    <shape type="sphere"><point name="center" x="0.6" y="0.5" z="-0.5"/><float name="radius" value="0.5"/>
        <bsdf type="roughconductor"><float name="alpha" value="0.2"/><string name="material" value="Al"/></bsdf></shape>
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.6" y="0.4"/><rotate x="1" angle="90"/><translate x="-0.5" y="2.99" z="-0.8"/></transform>
        <emitter type="area"><rgb name="radiance" value="40, 38, 34"/></emitter>
    </shape>
    <shape type="sphere"><point name="center" x="-2.80" y="0.40" z="-2.50"/><float name="radius" value="0.06"/>
        <emitter type="area"><rgb name="radiance" value="3.60, 2.00, 1.20"/></emitter></shape>
    <shape type="sphere"><point name="center" x="2.80" y="0.75" z="-2.50"/><float name="radius" value="0.06"/>
        <emitter type="area"><rgb name="radiance" value="1.20, 2.40, 3.60"/></emitter></shape>
    <shape type="sphere"><point name="center" x="-2.50" y="1.10" z="-2.80"/><float name="radius" value="0.06"/>
        <emitter type="area"><rgb name="radiance" value="3.20, 3.20, 1.60"/></emitter></shape>
    <shape type="sphere"><point name="center" x="-2.80" y="1.45" z="-1.50"/><float name="radius" value="0.06"/>
        <emitter type="area"><rgb name="radiance" value="1.20, 2.40, 3.60"/></emitter></shape>
    <shape type="sphere"><point name="center" x="2.80" y="0.40" z="-1.50"/><float name="radius" value="0.06"/>
        <emitter type="area"><rgb name="radiance" value="3.20, 3.20, 1.60"/></emitter></shape>
    <shape type="sphere"><point name="center" x="-1.50" y="0.75" z="-2.80"/><float name="radius" value="0.06"/>
        <emitter type="area"><rgb name="radiance" value="2.00, 3.60, 2.00"/></emitter></shape>
    <shape type="sphere"><point name="center" x="-2.80" y="1.10" z="-0.50"/><float name="radius" value="0.06"/>
        <emitter type="area"><rgb name="radiance" value="3.20, 3.20, 1.60"/></emitter></shape>
    <shape type="sphere"><point name="center" x="2.80" y="1.45" z="-0.50"/><float name="radius" value="0.06"/>
        <emitter type="area"><rgb name="radiance" value="2.00, 3.60, 2.00"/></emitter></shape>
    <shape type="sphere"><point name="center" x="-0.50" y="0.40" z="-2.80"/><float name="radius" value="0.06"/>
        <emitter type="area"><rgb name="radiance" value="3.60, 2.00, 1.20"/></emitter></shape>
    <shape type="sphere"><point name="center" x="-2.80" y="0.75" z="0.50"/><float name="radius" value="0.06"/>
        <emitter type="area"><rgb name="radiance" value="2.00, 3.60, 2.00"/></emitter></shape>
    <shape type="sphere"><point name="center" x="2.80" y="1.10" z="0.50"/><float name="radius" value="0.06"/>
        <emitter type="area"><rgb name="radiance" value="3.60, 2.00, 1.20"/></emitter></shape>
    <shape type="sphere"><point name="center" x="0.50" y="1.45" z="-2.80"/><float name="radius" value="0.06"/>
        <emitter type="area"><rgb name="radiance" value="1.20, 2.40, 3.60"/></emitter></shape>
    <shape type="sphere"><point name="center" x="-2.80" y="0.40" z="1.50"/><float name="radius" value="0.06"/>
        <emitter type="area"><rgb name="radiance" value="3.60, 2.00, 1.20"/></emitter></shape>
    <shape type="sphere"><point name="center" x="2.80" y="0.75" z="1.50"/><float name="radius" value="0.06"/>
        <emitter type="area"><rgb name="radiance" value="1.20, 2.40, 3.60"/></emitter></shape>
    <shape type="sphere"><point name="center" x="1.50" y="1.10" z="-2.80"/><float name="radius" value="0.06"/>
        <emitter type="area"><rgb name="radiance" value="3.20, 3.20, 1.60"/></emitter></shape>
    <shape type="sphere"><point name="center" x="-2.80" y="1.45" z="2.50"/><float name="radius" value="0.06"/>
        <emitter type="area"><rgb name="radiance" value="1.20, 2.40, 3.60"/></emitter></shape>
    <shape type="sphere"><point name="center" x="2.80" y="0.40" z="2.50"/><float name="radius" value="0.06"/>
        <emitter type="area"><rgb name="radiance" value="3.20, 3.20, 1.60"/></emitter></shape>
    <shape type="sphere"><point name="center" x="2.50" y="0.75" z="-2.80"/><float name="radius" value="0.06"/>
        <emitter type="area"><rgb name="radiance" value="2.00, 3.60, 2.00"/></emitter></shape>
</scene>
