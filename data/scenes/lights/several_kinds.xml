<!-- A room lit by lights of several kinds: three point lights, a spot light, a ceiling
     panel and a small sphere lamp, around a glass sphere and a rough metal one. `path`
     (as the integrator spec says) shoots a shadow ray to every point and spot light and
     one to an area light at every vertex; `guided` by default picks one light among all
     six by power (`light_sampling`). Try `-i guided` and `-D integrator=guided`. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="res" value="128"/>
    <default name="max_depth" value="8"/>
    <default name="integrator" value="path"/>
    <integrator type="$integrator">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="65"/>
        <transform name="to_world"><lookat origin="0, 1.5, 2.9" target="0, 0.9, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/><rfilter type="box"/></film>
    </sensor>
    <bsdf type="diffuse" id="wall"><rgb name="reflectance" value="0.6"/></bsdf>
    <bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.6, 0.15, 0.1"/></bsdf>
    <bsdf type="diffuse" id="green"><rgb name="reflectance" value="0.15, 0.5, 0.15"/></bsdf>
    <shape type="rectangle"><transform name="to_world"><scale value="3"/><rotate x="1" angle="-90"/></transform><ref id="wall"/></shape>
    <shape type="rectangle"><transform name="to_world"><scale value="3"/><rotate x="1" angle="90"/><translate y="3"/></transform><ref id="wall"/></shape>
    <shape type="rectangle"><transform name="to_world"><scale value="3"/><translate z="-3"/></transform><ref id="wall"/></shape>
    <shape type="rectangle"><transform name="to_world"><scale value="3"/><rotate y="1" angle="90"/><translate x="-3"/></transform><ref id="red"/></shape>
    <shape type="rectangle"><transform name="to_world"><scale value="3"/><rotate y="1" angle="-90"/><translate x="3"/></transform><ref id="green"/></shape>
    <shape type="rectangle"><transform name="to_world"><scale value="3"/><rotate y="1" angle="180"/><translate z="3.2"/></transform><ref id="wall"/></shape>
    <shape type="sphere"><point name="center" x="-0.75" y="0.6" z="-0.6"/><float name="radius" value="0.6"/>
        <bsdf type="dielectric"><float name="int_ior" value="1.5"/></bsdf></shape>
    <shape type="sphere"><point name="center" x="0.9" y="0.55" z="-1.1"/><float name="radius" value="0.55"/>
        <bsdf type="roughconductor"><float name="alpha" value="0.15"/><string name="material" value="Cu"/></bsdf></shape>
    <!-- Area lights: a ceiling panel and a small bright lamp low on the back wall. -->
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.5" y="0.3"/><rotate x="1" angle="90"/><translate x="0.3" y="2.99" z="-1.2"/></transform>
        <emitter type="area"><rgb name="radiance" value="18, 17, 15"/></emitter>
    </shape>
    <shape type="sphere"><point name="center" x="-2.2" y="0.35" z="-2.6"/><float name="radius" value="0.08"/>
        <emitter type="area"><rgb name="radiance" value="60, 40, 20"/></emitter></shape>
    <!-- Point lights of different colours and strengths, and a spot light. -->
    <emitter type="point"><point name="position" x="-1.8" y="2.4" z="0.8"/><rgb name="intensity" value="3, 3, 4"/></emitter>
    <emitter type="point"><point name="position" x="2.2" y="1.2" z="0.5"/><rgb name="intensity" value="1.5, 2.5, 1.5"/></emitter>
    <emitter type="point"><point name="position" x="0.0" y="0.4" z="1.5"/><rgb name="intensity" value="0.6, 0.5, 0.4"/></emitter>
    <emitter type="spot">
        <transform name="to_world"><lookat origin="1.5, 2.8, 1.5" target="0.9, 0.5, -1.1" up="0, 1, 0"/></transform>
        <rgb name="intensity" value="12, 11, 9"/>
        <float name="cutoff_angle" value="25"/><float name="beam_width" value="18"/>
    </emitter>
</scene>
