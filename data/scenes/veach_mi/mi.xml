<!-- kestrel's own version of Veach's multiple importance sampling test (thesis, fig. 9.2):
     four plates, from rough (nearest) to almost mirror-like (farthest), each tilted so
     it reflects the row of lights towards the camera; four spherical lights whose radius
     falls by about 3x from one to the next while their radiance grows as 1 / r^2, so
     every light emits the same power. -->
<scene version="3.0.0">
    <default name="spp" value="32"/>
    <default name="resx" value="384"/>
    <default name="resy" value="216"/>
    <default name="max_depth" value="-1"/>
    <integrator type="path">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="46"/>
        <transform name="to_world">
            <lookat origin="0, 2, 16" target="0, 2.4, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$resx"/>
            <integer name="height" value="$resy"/>
            <rfilter type="gaussian"/>
        </film>
    </sensor>

    <bsdf type="diffuse" id="backdrop">
        <rgb name="reflectance" value="0.35"/>
    </bsdf>
    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale value="30"/><rotate x="1" angle="-90"/><translate y="-1.5"/></transform>
        <ref id="backdrop"/>
    </shape>
    <shape type="rectangle" id="wall">
        <transform name="to_world"><scale value="30"/><translate z="-8"/></transform>
        <ref id="backdrop"/>
    </shape>
    <shape type="rectangle" id="plate_rough">
        <transform name="to_world">
            <scale x="4" y="0.55"/>
            <rotate x="1" angle="-73.772"/>
            <translate y="0.0" z="4.2"/>
        </transform>
        <bsdf type="roughconductor">
            <string name="distribution" value="beckmann"/>
            <float name="alpha" value="0.15"/>
            <string name="material" value="Ag"/>
            <rgb name="specular_reflectance" value="0.35"/>
        </bsdf>
    </shape>
    <shape type="rectangle" id="plate_glossy">
        <transform name="to_world">
            <scale x="4" y="0.55"/>
            <rotate x="1" angle="-69.247"/>
            <translate y="0.8" z="2.4"/>
        </transform>
        <bsdf type="roughconductor">
            <string name="distribution" value="beckmann"/>
            <float name="alpha" value="0.06"/>
            <string name="material" value="Ag"/>
            <rgb name="specular_reflectance" value="0.35"/>
        </bsdf>
    </shape>
    <shape type="rectangle" id="plate_shiny">
        <transform name="to_world">
            <scale x="4" y="0.55"/>
            <rotate x="1" angle="-63.896"/>
            <translate y="1.6" z="0.6"/>
        </transform>
        <bsdf type="roughconductor">
            <string name="distribution" value="beckmann"/>
            <float name="alpha" value="0.025"/>
            <string name="material" value="Ag"/>
            <rgb name="specular_reflectance" value="0.35"/>
        </bsdf>
    </shape>
    <shape type="rectangle" id="plate_mirrorlike">
        <transform name="to_world">
            <scale x="4" y="0.55"/>
            <rotate x="1" angle="-56.185"/>
            <translate y="2.4" z="-1.2"/>
        </transform>
        <bsdf type="roughconductor">
            <string name="distribution" value="beckmann"/>
            <float name="alpha" value="0.008"/>
            <string name="material" value="Ag"/>
            <rgb name="specular_reflectance" value="0.35"/>
        </bsdf>
    </shape>
    <shape type="sphere" id="light_0">
        <point name="center" x="-3.75" y="6.5" z="-3.0"/>
        <float name="radius" value="0.9"/>
        <emitter type="area">
            <rgb name="radiance" value="1.1111"/>
        </emitter>
    </shape>
    <shape type="sphere" id="light_1">
        <point name="center" x="-1.25" y="6.5" z="-3.0"/>
        <float name="radius" value="0.3"/>
        <emitter type="area">
            <rgb name="radiance" value="10.0000"/>
        </emitter>
    </shape>
    <shape type="sphere" id="light_2">
        <point name="center" x="1.25" y="6.5" z="-3.0"/>
        <float name="radius" value="0.1"/>
        <emitter type="area">
            <rgb name="radiance" value="90.0000"/>
        </emitter>
    </shape>
    <shape type="sphere" id="light_3">
        <point name="center" x="3.75" y="6.5" z="-3.0"/>
        <float name="radius" value="0.033"/>
        <emitter type="area">
            <rgb name="radiance" value="826.4463"/>
        </emitter>
    </shape>
</scene>
